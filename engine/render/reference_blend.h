// The reference blend: each pixel is the seam-weighted average of the valid layers there, i.e.
// the multi-band blender's bands = 0 behaviour (engine/blend/multiband_blender.h). With the
// nearest-feature owners as weights it copies each pixel from its owner: seams are hard cuts.
//
// ReferenceBlend honours the multi-band API exactly: the same BlendLayer inputs, the same
// outputs (3 floats per pixel and the coverage), the same origin check (a multiple of
// 2^bands, SOFFIT_CHECK). A pixel with valid layers but zero total weight (possible only with
// weights that do not form a partition) takes the plain mean of its valid layers, so covered
// pixels are never left black. Its result depends on the pixel alone: halo 0.
//
// Thread safety: pure; reentrant. Memory: none beyond the outputs.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/blend/multiband_blender.h"
#include "engine/render/region_blender.h"

namespace soffit {

// Writes the pixels of `out` (region-local; the whole region when omitted), packed rows.
void ReferenceBlend(int bands, int64_t origin_x, int64_t origin_y, int width, int height,
                    const std::vector<BlendLayer>& layers, float* out_rgb, float* out_alpha,
                    BlendRect out = BlendRect{0, 0, -1, -1});

// The RegionBlender over ReferenceBlend. `bands` only sets the origin the regions are aligned
// to (so the renderer's alignment path runs as it will with the multi-band blender).
class ReferenceBlender final : public RegionBlender {
 public:
  explicit ReferenceBlender(int bands = 0);
  int halo() const override { return 0; }
  int64_t origin_multiple() const override { return int64_t{1} << bands_; }
  int bands() const override { return 0; }
  std::string name() const override { return "reference (seam-weighted average)"; }
  int64_t ScratchBytes(int, int, int, int, int) const override { return 0; }
  void Blend(int64_t origin_x, int64_t origin_y, int width, int height, BlendRect out,
             const std::vector<BlendLayer>& layers, float* out_rgb,
             float* out_alpha) const override {
    ReferenceBlend(bands_, origin_x, origin_y, width, height, layers, out_rgb, out_alpha, out);
  }

 private:
  int bands_;
};

}  // namespace soffit
