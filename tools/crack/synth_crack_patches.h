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
//     pixels vary with it), centred with probability `on_crack` on a random crack vertex, with
//     probability `on_structure` on a formwork board joint, a survey marker or a chamfer edge
//     (dark lines and dark-edged structures
//     that are not cracks), and otherwise anywhere on the plane;
//   - pixels: the true reflectance (RenderTrueAlbedo) as grey with the cracks divided out,
//     randomised (the texture's contrast around its local tone scaled by up to
//     `max_texture_gain`, a grain of random scale and strength up to `max_grain`, the cracks'
//     contrast scaled by 0.6-1.3, cracks put back), sRGB-encoded, then a camera's
//     imperfections — a Gaussian blur of up to `max_blur_px`, an exposure gain and offset, a
//     gamma and sensor noise — all drawn per patch;
//   - mask: 255 where the (scaled) cracks take away at least `mask_darkening` of the light,
//     128 ("uncertain", crack_detector.h LabelBlocks) where they take away at least
//     `faint_darkening` (a crack that faint is hard to see, so blocks on it are neither crack
//     nor background samples), 0 elsewhere.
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
  double on_crack = 0.6;
  double on_structure =
      0.2;  // centred on a board joint, a marker or a chamfer edge (hard non-cracks)
  double mask_darkening = 0.10;   // crack (255) from this darkening up
  double faint_darkening = 0.02;  // uncertain (128) from this up to mask_darkening
  double max_blur_px = 1.0;
  double max_texture_gain = 3.0;  // texture contrast scaled by a log-uniform factor in [1, this]
  double max_grain = 0.12;        // relative strength of the added grain, uniform in [0, this]
  std::string save_dir;           // non-empty: write NNNN.png and NNNN_mask.png there
};

struct SynthPatch {
  GreyImage8 grey;
  GreyImage8 mask;  // 0 background, 128 uncertain, 255 crack
  double gsd_mm = 0;
};

Result<SynthPatch> RenderSynthPatch(const SynthPatchOptions& options, int index);

// Renders every patch and collects its block samples (group = patch index).
Result<DatasetSamples> CollectSynthSamples(const SynthPatchOptions& options,
                                           const CrackSampleOptions& sample_options);

}  // namespace soffit
