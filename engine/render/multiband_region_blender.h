// The multi-band blender (engine/blend/multiband_blender.h) as a RegionBlender, the one
// MakeRegionBlender (engine/render/region_blender.cpp) gives for any band count above 0.
//
// Thread safety: as MultiBandBlender (Blend is const and reentrant). Memory: one blend arena
// (MultiBandBlender::ScratchBytes) per tile blended at once, held until the blender is destroyed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "engine/blend/multiband_blender.h"
#include "engine/render/region_blender.h"
#include "io/scratch_pool.h"

namespace soffit {

class MultiBandRegionBlender final : public RegionBlender {
 public:
  explicit MultiBandRegionBlender(int bands) : blender_(MultiBandOptions{bands}) {}
  int halo() const override { return BlendHalo(blender_.options().bands); }
  int aligned_halo() const override { return BlendHaloAligned(blender_.options().bands); }
  int64_t origin_multiple() const override { return int64_t{1} << blender_.options().bands; }
  int bands() const override { return blender_.options().bands; }
  std::string name() const override {
    return "multi-band (" + std::to_string(blender_.options().bands) + " bands)";
  }
  // A session keeps one layer's pyramid at a time: its scratch does not grow with the layers.
  int64_t ScratchBytes(int width, int height, int out_width, int out_height,
                       int /*layers*/) const override {
    return MultiBandBlender::ScratchBytes(width, height, out_width, out_height,
                                          blender_.options().bands);
  }
  void Blend(int64_t origin_x, int64_t origin_y, int width, int height, BlendRect out,
             const std::vector<BlendLayer>& layers, float* out_rgb,
             float* out_alpha) const override {
    // An arena per concurrent tile, grown on the first tiles and reused after; the pool is the
    // blender's, so the arenas go with the render (not with TBB's long-lived workers).
    const ScratchPool<BlendScratch>::Lease scratch = scratch_.Take();
    MultiBandBlender::Session session(blender_, origin_x, origin_y, width, height, out,
                                      scratch.get());
    for (const BlendLayer& layer : layers) session.Add(layer);
    session.Finish(out_rgb, out_alpha);
  }

 private:
  MultiBandBlender blender_;
  mutable ScratchPool<BlendScratch> scratch_;
};

}  // namespace soffit
