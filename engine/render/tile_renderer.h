// TileRenderer: one finished canvas tile, as a pure function of (tile, halo).
//
//   1. footprints: the images that touch the tile (engine/render/footprint_index.h); none
//      means the tile is empty (alpha 0 everywhere) and nothing is read;
//   2. the blend region: the tile grown by the blender's halo, its origin moved down to a
//      multiple of the blender's origin_multiple() (engine/render/region_blender.h);
//   3. where every image touching the region is valid (engine/render/tile_warper.h,
//      TileWarper::Validity), dropping those with no valid sample;
//   4. seam owners by the nearest-feature rule (engine/render/seam_owner.h), or, given a
//      label layer (engine/render/seam_labels.h, e.g. graph-cut seams), by its labels where
//      they name a valid image: weight 1 for the owner, 0 for the others;
//   5. warp the images that own a pixel of the region (resampling and the photometric
//      correction); the others have weight 0 everywhere and would add nothing to the blend;
//   6. blend (RegionBlender) and keep the tile's pixels: linear RGB and coverage, or 8-bit
//      sRGB RGBA with alpha 255 where covered and 0 (no data, colour 0) elsewhere.
// Every step reads only absolute canvas coordinates and global inputs (alignment,
// photometric model), so neighbouring tiles agree on shared context and the output is the
// same whatever the tile size, the order or the thread count.
//
// Thread safety: immutable; the Render methods are const and may run on any number of
// threads, each with its own Scratch (never shared). Memory: the Scratch, about
// ScratchBytes(...) per thread, reused from tile to tile.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/align/alignment.h"
#include "engine/render/footprint_index.h"
#include "engine/render/pixel_rect.h"
#include "engine/render/region_blender.h"
#include "engine/render/seam_labels.h"
#include "engine/render/seam_owner.h"
#include "engine/render/tile_warper.h"
#include "io/status.h"

namespace soffit {

struct TileRenderStats {
  int layers = 0;  // images blended into the tile, those owning a pixel of its region (0: empty)
  int64_t region_pixels = 0;
};

class TileRenderer {
 public:
  struct Scratch {
    std::vector<int> tile_images, region_images, images;
    std::vector<WarpedLayer> layers;
    TileWarper::Scratch warp;
    SeamOwner::Scratch seams;
    std::vector<int32_t> owner;
    std::vector<uint8_t> owns;  // per image in `images`: owns a pixel of the region
    std::vector<float> rgb, alpha;
  };

  // Every pointer is borrowed and must outlive the renderer. `labels` may be null: the
  // nearest-feature seams.
  TileRenderer(const FootprintIndex* footprints, const TileWarper* warper,
               const RegionBlender* blender, const SeamLabels* labels = nullptr);

  // The region blended for `tile`: grown by the blender's halo, origin aligned.
  PixelRect BlendRegion(const PixelRect& tile) const { return BlendRegion(*blender_, tile); }
  static PixelRect BlendRegion(const RegionBlender& blender, const PixelRect& tile);

  // Linear RGB (3 floats per pixel) and coverage (1 float) of `tile`, packed rows; `owner`
  // (may be null) gets the owning image index per pixel, -1 where nothing is valid.
  Status RenderLinear(const PixelRect& tile, Scratch* scratch, float* rgb, float* alpha,
                      int32_t* owner, TileRenderStats* stats = nullptr) const;
  // 8-bit sRGB RGBA of `tile`, rows `stride` bytes apart (0: packed).
  Status RenderRgba8(const PixelRect& tile, Scratch* scratch, uint8_t* out, int64_t stride = 0,
                     TileRenderStats* stats = nullptr) const;

  // Scratch bytes a thread needs for tiles of `tile_size` whose blend regions (BlendRegion)
  // are at most `region`'s size, touched by at most `layers` images whose sources are at most
  // `source_pixels` pixels each, blended by `blender` (for the run's memory plan, which is
  // made before the renderer exists). The scratch keeps its capacity from tile to tile, so
  // the largest region and the most layers bound it.
  static int64_t ScratchBytes(const RegionBlender& blender, const PixelRect& region,
                              int64_t tile_size, int layers, int64_t source_pixels);

 private:
  // Steps 1-5 over the blend region, then the blend; results in scratch->rgb / alpha.
  Status BlendTile(const PixelRect& tile, Scratch* scratch, PixelRect* region,
                   TileRenderStats* stats) const;

  const FootprintIndex* footprints_;
  const TileWarper* warper_;
  const RegionBlender* blender_;
  const SeamLabels* labels_;
  SeamOwner seams_;
};

}  // namespace soffit
