// Synthetic crack patches with ground truth, made from the project's own synthetic concrete
// (tools/synth): the training data of soffit's default crack model, so that the model the
// project ships owes nothing to third-party data sets.
//
// Patch i of a set is a pure function of (options, i):
//   - surface: scene k = i / patches_per_scene is `soffit synth --preset demo` with seed
//     DeriveSeed(seed, "scene", k), 12 rig instants per strip and a crack density of
//     `crack_density` networks per square metre (more cracks than a real soffit, so patches
//     are not mostly empty);
//   - view: a ground sample distance log-uniform in [gsd_min_mm, gsd_max_mm] (crack widths in
//     pixels vary with it), centred with probability `on_crack` on a random crack vertex and
//     otherwise anywhere on the plane;
//   - pixels: the true texture (RenderTrueTexture) as grey, then a camera's imperfections —
//     an exposure gain and offset, a gamma, a Gaussian blur of up to `max_blur_px` and sensor
//     noise — drawn per patch;
//   - mask: pixels where the cracks take away at least `mask_darkening` of the light (a crack
//     that faint is hard to see; fainter ones are neither crack nor background samples but
//     fall in the ambiguous band of the block labels).
//
// Thread safety: free functions; CollectSynthSamples renders patches in parallel.
// Memory: one scene per worker (the crack network, kilobytes) and a patch per worker.
#pragma once

#include <cstdint>
#include <string>

#include "io/status.h"
#include "tools/crack/crack_dataset.h"
#include "tools/crack/labelled_images.h"

namespace soffit {

struct SynthPatchOptions {
  int count = 400;
  uint64_t seed = 1;
  int width = 480;
  int height = 320;
  int patches_per_scene = 20;
  double crack_density = 3.0;
  double gsd_min_mm = 0.3;
  double gsd_max_mm = 1.0;
  double on_crack = 0.75;
  double mask_darkening = 0.06;
  double max_blur_px = 1.0;
  std::string save_dir;  // non-empty: write NNNN.png and NNNN_mask.png there
};

struct SynthPatch {
  GreyImage8 grey;
  GreyImage8 mask;  // 0 / 255
  double gsd_mm = 0;
};

Result<SynthPatch> RenderSynthPatch(const SynthPatchOptions& options, int index);

// Renders every patch and collects its block samples (group = patch index).
Result<DatasetSamples> CollectSynthSamples(const SynthPatchOptions& options,
                                           const CrackSampleOptions& sample_options);

}  // namespace soffit
