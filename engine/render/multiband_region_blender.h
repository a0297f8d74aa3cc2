// The multi-band blender (engine/blend/multiband_blender.h) as a RegionBlender, the one
// MakeRegionBlender (engine/render/region_blender.cpp) gives for any band count above 0.
//
// Thread safety: as MultiBandBlender (Blend is const and reentrant).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "engine/blend/multiband_blender.h"
#include "engine/render/region_blender.h"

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
    // One arena per thread, grown on its first tiles and reused after.
    thread_local BlendScratch scratch;
    MultiBandBlender::Session session(blender_, origin_x, origin_y, width, height, out, &scratch);
    for (const BlendLayer& layer : layers) session.Add(layer);
    session.Finish(out_rgb, out_alpha);
  }

 private:
  MultiBandBlender blender_;
};

}  // namespace soffit
