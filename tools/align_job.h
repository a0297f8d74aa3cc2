// The alignment job that `soffit align` and `soffit mosaic` share: select, match, observe
// markers and lines, solve (docs/alignment.md). Options are registered on either command
// with AddAlignJobOptions, so both spell every flag the same way.
// Thread safety: RunAlignJob runs one job at a time on TBB's pool.
#pragma once

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "engine/align/align_options.h"
#include "engine/align/alignment.h"
#include "engine/match/survey_matching.h"
#include "io/survey.h"

namespace soffit {

struct AlignJobOptions {
  std::string levels = "group,strip,plane,global";
  std::string loss = "huber";
  int threads = 0;
  bool select = false;
  double select_low = 0.55, select_high = 0.65;
  bool no_lines = false;
  bool no_markers = false;
  bool no_loop_closures = false;
  // Pose-less input whose solve estimated a lens: times to match again with it (the matcher
  // undistorting every image) and solve again (RunAlignJob; docs/alignment.md). 0 by default:
  // on the demo survey it admitted 66 loop closures instead of 3 but the median rose from 4.2
  // to 5.0 px, at the cost of a second matching; with the centre estimated on a one-camera
  // survey two of them took the median from 12.9 to 0.53 px.
  int lens_rematches = 0;
  bool lens_centre = false;  // AlignOptions::lens_centre
  AlignOptions align;
  SurveyMatchOptions match;
};

void AddAlignJobOptions(CLI::App* cmd, AlignJobOptions* options);

struct AlignJobResult {
  Alignment alignment;  // indices of `survey` (deselected images unplaced, with the reason)
  SurveyMatches matches;  // of the selected survey; for the summary
  int markers = 0;        // marker observations used
  int lines = 0;          // line sample sets used
};

// `survey` is loaded and its images checked; `manifest` is how the user named it (for
// alignment.json); `store` is the feature/match folder. Throws StatusError on failure.
AlignJobResult RunAlignJob(const Survey& survey, const std::string& manifest,
                           AlignJobOptions options, const std::filesystem::path& store);

// The closing lines on stderr, then `output` on stdout.
void PrintAlignSummary(const AlignJobResult& result, const std::string& output);

}  // namespace soffit
