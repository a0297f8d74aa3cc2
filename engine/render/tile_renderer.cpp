#include "engine/render/tile_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "engine/check.h"
#include "engine/render/srgb_transfer.h"

namespace soffit {

TileRenderer::TileRenderer(const FootprintIndex* footprints, const TileWarper* warper,
                           const RegionBlender* blender, const SeamLabels* labels)
    : footprints_(footprints),
      warper_(warper),
      blender_(blender),
      labels_(labels),
      seams_(footprints) {}

PixelRect TileRenderer::BlendRegion(const RegionBlender& blender, const PixelRect& tile) {
  // A tile on the blender's grid needs the smaller aligned halo: canvas tiles of a size that
  // is a multiple of 2^bands all are, except the last column and row.
  const int64_t m = blender.origin_multiple();
  const bool aligned = tile.x % m == 0 && tile.y % m == 0 && tile.width % m == 0 &&
                       tile.height % m == 0;
  return tile.Grown(aligned ? blender.aligned_halo() : blender.halo()).WithAlignedOrigin(m);
}

int64_t TileRenderer::ScratchBytes(const RegionBlender& blender, const PixelRect& region,
                                   int64_t tile_size, int layers, int64_t source_pixels) {
  const int64_t px = region.pixel_count();
  // Per layer: warped RGB (12) + validity (1); per pixel: the warper's positions and flat
  // field (12), the owner (4), which is also every layer's seam weight; the tile's blend
  // output (16 per pixel).
  const int64_t per_pixel = int64_t{layers} * 13 + 12 + 4;
  // The source region of one warp: the region at up to 2x the canvas scale (the MIP level
  // leaves at most a 2x reduction), plus the kernel, but never more than the image.
  const int64_t source =
      std::min(source_pixels, (2 * region.width + 8) * (2 * region.height + 8)) * 6;
  const int t = static_cast<int>(tile_size);
  return px * per_pixel + tile_size * tile_size * 16 + source +
         blender.ScratchBytes(static_cast<int>(region.width), static_cast<int>(region.height), t,
                              t, layers);
}

Status TileRenderer::BlendTile(const PixelRect& tile, Scratch* s, PixelRect* region_out,
                               TileRenderStats* stats) const {
  TileRenderStats st;
  const PixelRect region = BlendRegion(tile);
  *region_out = region;
  st.region_pixels = region.pixel_count();
  footprints_->Query(tile, &s->tile_images);
  s->images.clear();
  if (!s->tile_images.empty()) {
    footprints_->Query(region, &s->region_images);
    if (s->layers.size() < s->region_images.size()) s->layers.resize(s->region_images.size());
    // The seams need only where each image is valid; the pixels come after (step 5).
    size_t used = 0;
    for (int image : s->region_images) {
      WarpedLayer& layer = s->layers[used];
      warper_->Validity(image, region, &s->warp, &layer);
      if (layer.valid_count == 0) continue;
      s->images.push_back(image);
      ++used;
    }
  }
  const size_t layers = s->images.size();
  const int64_t n = region.pixel_count();
  s->rgb.assign(static_cast<size_t>(tile.pixel_count()) * 3, 0.0f);
  s->alpha.assign(static_cast<size_t>(tile.pixel_count()), 0.0f);
  if (layers == 0) {
    if (stats != nullptr) *stats = st;
    return Status::Ok();
  }

  std::vector<const uint8_t*> valid(layers);
  for (size_t l = 0; l < layers; ++l) valid[l] = s->layers[l].valid.data();
  s->owner.resize(static_cast<size_t>(n));
  seams_.Assign(region, s->images, valid, &s->seams, s->owner.data());
  if (labels_ != nullptr) labels_->Apply(region, s->images, valid, s->owner.data());

  // Only the images that own a pixel of the region are resampled and blended. The owners are
  // every layer's seam weight (1 where it owns), so one that owns nothing has weight 0 over
  // the region and adds nothing (the RegionBlender contract); and every valid pixel has an
  // owner, so the owners' validity covers what all the images' did. On a survey whose frames
  // overlap several times most images touching a region own nothing in it: skipping them
  // saves their source reads and resampling, not a bit of the output. The owners are mapped
  // twice (Validity above, Warp here): keeping every image's sample positions from the first
  // pass instead would hold 12 bytes per pixel per image touching the region.
  s->owns.assign(layers, 0);
  for (int64_t k = 0; k < n; ++k) {
    const int32_t o = s->owner[static_cast<size_t>(k)];
    if (o >= 0) s->owns[static_cast<size_t>(o)] = 1;
  }
  std::vector<BlendLayer> blend;
  blend.reserve(layers);
  for (size_t l = 0; l < layers; ++l) {
    if (s->owns[l] == 0) continue;
    WarpedLayer& layer = s->layers[l];
    SOFFIT_RETURN_IF_ERROR(warper_->Warp(s->images[l], region, &s->warp, &layer));
    BlendLayer b;
    b.rgb = layer.rgb.data();
    b.valid = layer.valid.data();
    b.owner = s->owner.data();
    b.owner_id = static_cast<int32_t>(l);  // the owners name positions in s->images
    blend.push_back(b);
  }
  st.layers = static_cast<int>(blend.size());
  SOFFIT_CHECK(region.width <= (int64_t{1} << 30) && region.height <= (int64_t{1} << 30),
               "blend region too large");
  const BlendRect out{static_cast<int>(tile.x - region.x), static_cast<int>(tile.y - region.y),
                      static_cast<int>(tile.width), static_cast<int>(tile.height)};
  blender_->Blend(region.x, region.y, static_cast<int>(region.width),
                  static_cast<int>(region.height), out, blend, s->rgb.data(), s->alpha.data());
  // The owners are reported by image index, not layer position.
  for (int64_t k = 0; k < n; ++k) {
    int32_t& o = s->owner[static_cast<size_t>(k)];
    if (o >= 0) o = s->images[static_cast<size_t>(o)];
  }
  if (stats != nullptr) *stats = st;
  return Status::Ok();
}

Status TileRenderer::RenderLinear(const PixelRect& tile, Scratch* s, float* rgb, float* alpha,
                                  int32_t* owner, TileRenderStats* stats) const {
  PixelRect region;
  SOFFIT_RETURN_IF_ERROR(BlendTile(tile, s, &region, stats));
  const bool have_owner = !s->images.empty();
  std::memcpy(rgb, s->rgb.data(), static_cast<size_t>(tile.pixel_count()) * 3 * 4);
  std::memcpy(alpha, s->alpha.data(), static_cast<size_t>(tile.pixel_count()) * 4);
  for (int64_t j = 0; j < tile.height; ++j) {
    const int64_t src = (tile.y + j - region.y) * region.width + (tile.x - region.x);
    const int64_t dst = j * tile.width;
    if (owner != nullptr) {
      for (int64_t i = 0; i < tile.width; ++i) {
        owner[dst + i] = have_owner ? s->owner[static_cast<size_t>(src + i)] : -1;
      }
    }
  }
  return Status::Ok();
}

Status TileRenderer::RenderRgba8(const PixelRect& tile, Scratch* s, uint8_t* out, int64_t stride,
                                 TileRenderStats* stats) const {
  if (stride == 0) stride = tile.width * 4;
  PixelRect region;
  SOFFIT_RETURN_IF_ERROR(BlendTile(tile, s, &region, stats));
  for (int64_t j = 0; j < tile.height; ++j) {
    uint8_t* row = out + j * stride;
    const float* c = s->rgb.data() + 3 * j * tile.width;
    const float* a = s->alpha.data() + j * tile.width;
    for (int64_t i = 0; i < tile.width; ++i) {
      const float alpha = std::clamp(a[i], 0.0f, 1.0f);
      uint8_t* p = row + 4 * i;
      if (alpha <= 0.0f) {
        p[0] = p[1] = p[2] = p[3] = 0;
        continue;
      }
      p[0] = LinearToSrgb8(c[3 * i]);
      p[1] = LinearToSrgb8(c[3 * i + 1]);
      p[2] = LinearToSrgb8(c[3 * i + 2]);
      p[3] = static_cast<uint8_t>(std::lround(alpha * 255.0f));
    }
  }
  return Status::Ok();
}

}  // namespace soffit
