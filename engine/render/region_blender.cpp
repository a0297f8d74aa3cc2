#include "engine/render/region_blender.h"

#include "engine/render/multiband_region_blender.h"
#include "engine/render/reference_blend.h"

namespace soffit {

std::unique_ptr<RegionBlender> MakeRegionBlender(int bands, double overlap_px) {
  // Until the multi-band implementation is merged, every request gets the reference blend,
  // aligned as the requested bands would be; docs/rendering.md ("Wiring the multi-band
  // blender") gives the body this function takes then, with MultiBandRegionBlender.
  (void)overlap_px;
  return std::make_unique<ReferenceBlender>(bands > 0 ? bands : 0);
}

}  // namespace soffit
