// `soffit synth` as a library call: renders a synthetic survey into a folder.
//
//   DIR/survey.json   the manifest (rough poses only), written last
//   DIR/images/       one file per image, e.g. images/s00_f000_c0.jpg
//   DIR/truth/        the ground truth (synth_truth.h)
//
// The output folder is created if needed. An existing empty folder is used as is; an
// existing folder holding a survey.json or the marker file .soffit-synth (written first, so an
// interrupted run is recognised too) is taken to be an earlier survey and its survey.json,
// images/ and truth/ are replaced; any other non-empty folder is refused, so a typo cannot
// wipe a folder of real photographs.
//
// Images are rendered in parallel (TBB, one image per task, at most one image in flight per
// worker thread) and streamed to disk row by row, so peak memory is a few rows per thread
// plus the scene, whatever the survey's size. Every image is a pure function of the
// parameters and its index: the output is byte-identical for any thread count.
//
// Thread safety: one call at a time per output folder.
#pragma once

#include <cstdint>
#include <filesystem>

#include "io/status.h"
#include "tools/synth/synth_params.h"

namespace soffit {

struct SynthOptions {
  int threads = 0;       // worker threads; 0 = every core
  bool progress = true;  // report progress (soffit::Progress) while rendering
};

struct SynthSummary {
  int images = 0;
  int instants = 0;
  int strips = 0;
  int cameras = 0;
  int64_t canvas_width = 0;
  int64_t canvas_height = 0;
  int crack_networks = 0;
  int markers = 0;
  int blurred_images = 0;
  int duplicate_images = 0;
  int64_t image_bytes = 0;  // on disk
  double seconds = 0;
};

Result<SynthSummary> GenerateSynthSurvey(const SynthParams& params,
                                         const std::filesystem::path& out_dir,
                                         const SynthOptions& options = {});

}  // namespace soffit
