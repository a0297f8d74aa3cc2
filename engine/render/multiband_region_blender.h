// The multi-band blender (engine/blend/multiband_blender.h) as a RegionBlender, ready for
// MakeRegionBlender (engine/render/region_blender.cpp) once the blender's implementation is
// merged. Header-only, so it compiles against the blender's header today (the renderer's
// build checks that the APIs fit) without needing the implementation until it is used.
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
  int64_t origin_multiple() const override { return int64_t{1} << blender_.options().bands; }
  int bands() const override { return blender_.options().bands; }
  std::string name() const override {
    return "multi-band (" + std::to_string(blender_.options().bands) + " bands)";
  }
  // The blender's header: about (layers + 2) x 4/3 x pixels x 4 floats per call.
  int64_t ScratchBytes(int64_t pixels, int layers) const override {
    return (int64_t{layers} + 2) * pixels * 4 * 4 * 4 / 3;
  }
  void Blend(int64_t origin_x, int64_t origin_y, int width, int height,
             const std::vector<BlendLayer>& layers, float* out_rgb,
             float* out_alpha) const override {
    blender_.Blend(origin_x, origin_y, width, height, layers, out_rgb, out_alpha);
  }

 private:
  MultiBandBlender blender_;
};

}  // namespace soffit
