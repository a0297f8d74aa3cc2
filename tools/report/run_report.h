// The report of a mosaic run: OUTDIR/report.json (docs/report.md) and OUTDIR/report.html, a
// single self-contained page (inline SVG plots, no script, no network) an inspector can open
// anywhere or attach to an inspection record.
//
// Contents: run settings, per-stage time and peak memory, images used and left out with the
// reasons, match statistics, the alignment's residual histogram, error along each strip
// (pair residuals, and registration error against the truth when the survey is synthetic), a
// footprint map of all images coloured by strip, crack statistics and the density legend.
//
// Thread safety: free functions over plain values. Both files are written atomically.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/align/alignment.h"
#include "io/image_check.h"
#include "io/status.h"
#include "io/survey.h"
#include "tools/evaluate/registration_error.h"

namespace soffit {

struct StageRecord {
  std::string name;          // "align", "render", "cracks", ...
  double seconds = 0;
  int64_t peak_rss_bytes = 0;  // the process's peak resident set at the end of the stage
  bool reused = false;         // taken from a checkpoint of an earlier run
  std::string detail;          // one line: what it produced
  // What the process holds resident once the stage is over and its freed heap is handed back:
  // the base the next stage's memory plan stands on (0 when not measured).
  int64_t resident_after_bytes = 0;
};

struct RunReport {
  std::string title;
  nlohmann::json settings = nlohmann::json::object();  // the command's options
  std::vector<StageRecord> stages;
  const Survey* survey = nullptr;        // required
  const Alignment* alignment = nullptr;  // required
  std::optional<RegistrationReport> truth;  // when the survey has a synthetic truth
  nlohmann::json cracks = nullptr;          // crack statistics, when cracks ran
  std::vector<SkippedImage> skipped;        // bad images left out under --on-bad-image=skip
  std::vector<std::pair<std::string, std::string>> outputs;  // (what, path relative to OUTDIR)
};

nlohmann::json ReportJson(const RunReport& report);
std::string ReportHtml(const RunReport& report);
// Writes report.json and report.html into `dir`.
Status WriteReport(const RunReport& report, const std::filesystem::path& dir);

}  // namespace soffit
