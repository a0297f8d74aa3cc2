#include "engine/render/region_blender.h"

#include "engine/render/multiband_region_blender.h"
#include "engine/render/reference_blend.h"

namespace soffit {

std::unique_ptr<RegionBlender> MakeRegionBlender(int bands, double overlap_px) {
  // bands == 0 asks for the plain seam-weighted average; a negative count means "from the
  // overlap width".
  if (bands == 0) return std::make_unique<ReferenceBlender>(0);
  return std::make_unique<MultiBandRegionBlender>(bands > 0 ? bands : BandsForOverlap(overlap_px));
}

}  // namespace soffit
