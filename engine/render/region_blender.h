// RegionBlender: how the renderer blends the layers of one canvas region, so that the
// reference blender (engine/render/reference_blend.h) and the multi-band blender
// (engine/blend/multiband_blender.h) are interchangeable.
//
// Contract (the multi-band blender's, engine/blend/multiband_blender.h): Blend() receives
// layers over the region [origin_x, origin_x + width) x [origin_y, origin_y + height), each
// with 3 floats of linear RGB, a seam weight (1 where the layer owns the pixel: a float array,
// or an owner array shared by the layers, BlendLayer::owner) and a validity mask per pixel; it
// writes, for the rectangle `out` of the region only (the tile: computing the halo's pixels
// too would be work thrown away), 3 floats per pixel and the coverage (1 where some layer is
// valid), packed rows of out.width. A layer whose weight is 0 over the whole region adds
// nothing but its validity to the coverage: where the weights partition the valid pixels (an
// owner per pixel, as the renderer gives them) such a layer can be left out without changing a
// bit, and the renderer does so (engine/render/tile_renderer.h).
//
// The region's origin must be a multiple of origin_multiple(), and a result pixel may depend
// on inputs up to halo() pixels away (aligned_halo() for an `out` whose four edges lie on
// multiples of origin_multiple()); the renderer therefore blends each tile grown by that halo
// with its origin moved down to a multiple of origin_multiple().
//
// MakeRegionBlender(bands, overlap_px) is the one place that picks the implementation.
//
// Thread safety: Blend() is const and reentrant; one blender serves every thread. Memory: the
// scratch of the calls in flight, which a blender may keep between calls (one arena per
// concurrent call) but frees when it is destroyed, never leaving it on the calling threads.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "engine/blend/multiband_blender.h"

namespace soffit {

class RegionBlender {
 public:
  virtual ~RegionBlender() = default;
  virtual int halo() const = 0;
  // The halo an `out` whose edges all lie on multiples of origin_multiple() needs (<= halo()).
  virtual int aligned_halo() const { return halo(); }
  virtual int64_t origin_multiple() const = 0;
  // Bands below full resolution (0: a plain weighted average).
  virtual int bands() const = 0;
  virtual std::string name() const = 0;
  // Scratch bytes one call needs for a `width` x `height` region computing an `out_width` x
  // `out_height` rectangle of it from `layers` layers (held by the blender between calls, one
  // arena per call in flight: it is reused tile after tile).
  virtual int64_t ScratchBytes(int width, int height, int out_width, int out_height,
                               int layers) const = 0;
  virtual void Blend(int64_t origin_x, int64_t origin_y, int width, int height, BlendRect out,
                     const std::vector<BlendLayer>& layers, float* out_rgb,
                     float* out_alpha) const = 0;
};

// `bands` < 0: automatic, from the overlap width `overlap_px` between neighbouring footprints
// (BandsForOverlap); 0: the reference blender (the seam-weighted average, a hard cut for 0/1
// weights); otherwise the multi-band blender with that many bands. docs/rendering.md, "Blend".
std::unique_ptr<RegionBlender> MakeRegionBlender(int bands, double overlap_px);

}  // namespace soffit
