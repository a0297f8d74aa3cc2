// What a survey amounts to before any work is done: counts, extent, the canvas it will make
// and the disk its outputs will need. Used by `soffit info` and by the run report.
//
// The output estimate assumes JPEG quality 85 on concrete texture, measured at about
// kJpegBytesPerPixel per canvas pixel for the whole pyramid (levels add a third); it is a
// planning figure, not a promise. Thread safety: plain values and a pure function.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/canvas.h"
#include "io/survey.h"

namespace soffit {

struct StripSummary {
  int strip = 0;
  int images = 0;
  int instants = 0;  // distinct orders: rig exposures
};

struct SurveySummary {
  int cameras = 0;
  int images = 0;
  std::vector<StripSummary> strips;
  bool has_poses = false;
  int planes = 0, lines = 0, markers = 0;
  double extent_u_m = 0, extent_v_m = 0;    // the canvas plane's extent
  // Where the rough poses put the image corners on the plane, (u, v) metres; NaN without poses.
  double footprint_u_min = 0, footprint_u_max = 0, footprint_v_min = 0, footprint_v_max = 0;
  CanvasGeometry canvas;                    // width = height = 0 without poses
  int64_t canvas_tiles = 0;
  double input_megapixels = 0;
  double estimated_tiff_bytes = 0;          // pyramidal JPEG TIFF
  double estimated_dzi_bytes = 0;
  double estimated_scratch_bytes = 0;       // uncompressed canvas spilled by the tile cache
};

constexpr double kJpegBytesPerPixel = 0.35;

SurveySummary Summarize(const Survey& survey);
nlohmann::json SummaryToJson(const SurveySummary& summary);
// A few lines for the terminal.
std::string SummaryToText(const Survey& survey, const SurveySummary& summary);

}  // namespace soffit
