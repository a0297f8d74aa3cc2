// soffit blend LAYER.tif ... -o OUT: the Enblend step of a Hugin workflow. Pre-warped RGBA
// layers placed on one canvas by their TIFF position tags are blended multi-band, tile by
// tile in bounded memory, into a pyramidal (or flat) TIFF and/or Deep Zoom.
//
// Seams follow the nearest-feature rule: a canvas pixel belongs to the valid layer whose alpha
// border is farthest from it. Each layer's distance to its border is computed once, on a grid
// of cells a few pixels wide (a distance transform of its coverage), and read back by bilinear
// interpolation, so a pixel's owner is a pointwise function of the canvas position and every
// tile agrees on it. Each blend tile is blended with BlendHaloAligned(bands) of context and
// only its own pixels are kept (engine/blend/multiband_blender.h), so the output does not
// depend on the tile size or the thread count.
#include <malloc.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "engine/blend/coarse_bands.h"
#include "engine/blend/multiband_blender.h"
#include "io/byte_size.h"
#include "io/image_reader.h"
#include "io/layer_placement.h"
#include "io/process_memory.h"
#include "io/progress.h"
#include "tiles/pyramid_builder.h"
#include "tiles/tile_cache.h"
#include "tools/blend_layer_rows.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/layer_distance_field.h"
#include "tools/memory_plan.h"
#include "tools/output_options.h"

namespace soffit {
namespace {

// Without --bands, the tiles': 2^bands about a quarter of the typical overlap (the seam sits
// mid-overlap and the coarsest band's weights spread about 2 x 2^bands to either side),
// capped so the halo (3 x 2^bands) stays a small multiple of the tile.
constexpr int kMaxDefaultBands = 7;
// Two stages allow more: up to 10 on the coarse canvas above the tiles' bands.
constexpr int kMaxBands = 14;

struct BlendArgs {
  std::vector<std::string> layers;
  std::string output;
  int bands = -1;      // -1: from the overlap
  int tile_bands = 3;  // bands blended per tile; the rest once, on the coarse canvas
  std::string memory = "512MiB";
  int threads = 0;
  // Rows of tiles are what the layers' windows hold (LayerWindows): 256 keeps them to about
  // 300 rows of every layer a row of tiles meets, at no cost in time on the bench sets.
  int blend_tile = 256;
  // Pixels of canvas width the tiles go down at a time (whole tiles, at least one); 0: the
  // widest whose layer windows fit an eighth of the budget.
  int64_t blend_stripe = 0;
  std::string scratch;
  bool flat = false;
  bool blend_all = false;
  OutputOptions out;
};

struct Layer {
  std::filesystem::path path;
  LayerPlacement place;
  int colour_channels = 3;
  DistanceField dist;
  int64_t x0() const { return place.x; }
  int64_t y0() const { return place.y; }
  int64_t x1() const { return place.x + place.width; }
  int64_t y1() const { return place.y + place.height; }
};
// A rectangle [x0, x1) x [y0, y1).
struct Rect64 {
  int64_t x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

// Per-thread buffers of one blend tile; sized on first use, reused after.
struct TileWork {
  BlendScratch scratch;
  struct Candidate {
    // Colour + alpha as stored, over [ix0, ix1) x [iy0, iy1): the layer's window of rows
    // (LayerWindows), `stride` bytes per row.
    const uint8_t* px = nullptr;
    int64_t stride = 0;
    int pixel_bytes = 0;
    std::vector<uint8_t> valid;  // region-sized
    int64_t ix0 = 0, iy0 = 0, ix1 = 0, iy1 = 0;
    // The samples of canvas pixel (x, y).
    const uint8_t* at(int64_t x, int64_t y) const {
      return px + (y - iy0) * stride + (x - ix0) * pixel_bytes;
    }
  };
  std::vector<Candidate> cand;  // per candidate layer
  std::vector<uint16_t> owner;  // candidate index per region pixel
  std::vector<float> best;      // one region row: the deepest distance so far
  std::vector<float> dist;      // one region row: the current candidate's distance
  std::vector<uint8_t> count;   // one region row: valid layers, capped at 2
  std::vector<float> dist_row;  // one layer's cells, interpolated vertically
  std::vector<int> cell_x;      // per candidate and region column: its distance cell
  std::vector<float> frac_x;    // and the fraction between that cell and the next
  std::vector<int64_t> owned;   // per candidate: pixels it owns in a blended sub-region
  std::vector<float> weight;
  std::vector<float> rgb;
  std::vector<float> out_rgb;
  std::vector<float> out_alpha;
  std::vector<uint8_t> pixels;  // the tile, where it does not go straight to the cache
  uint8_t* out = nullptr;       // BlendTile's output and its row stride in bytes
  int64_t out_stride = 0;
  std::vector<uint16_t> cells;        // per region row and cell: its owner or kMixed
  std::vector<uint16_t> block_owner;  // per block: a candidate, kMixed or kEmpty
  std::vector<Rect64> rects;          // blended rectangles, in blocks
  TopExpansion expansion;             // single-owner blocks' coarse correction
  std::vector<float> zeros;           // their correction in one stage
};

// Owner codes: a candidate index, or none; blocks also take kMixed (blended) and kEmpty
// (nothing covered).
constexpr uint16_t kNoOwner = 0xFFFF;
constexpr uint16_t kMixed = 0xFFFE;
constexpr uint16_t kEmpty = 0xFFFD;

// The region of tile (tx, ty): the tile plus the halo, clipped to the canvas (outside it no
// layer is valid, which the blender treats exactly like a footprint's outside).
void TileRegion(int64_t tx, int64_t ty, int tile, int halo, int64_t canvas_w, int64_t canvas_h,
                int64_t* x0, int64_t* y0, int64_t* x1, int64_t* y1) {
  *x0 = std::max<int64_t>(0, tx * tile - halo);
  *y0 = std::max<int64_t>(0, ty * tile - halo);
  *x1 = std::min<int64_t>(canvas_w, (tx + 1) * tile + halo);
  *y1 = std::min<int64_t>(canvas_h, (ty + 1) * tile + halo);
}

// Layers whose rectangle meets [x0, x1) x [y0, y1), in command-line order.
std::vector<int> Candidates(const std::vector<Layer>& layers, int64_t x0, int64_t y0, int64_t x1,
                            int64_t y1) {
  std::vector<int> c;
  for (int k = 0; k < static_cast<int>(layers.size()); ++k) {
    const Layer& l = layers[k];
    if (l.x0() < x1 && l.x1() > x0 && l.y0() < y1 && l.y1() > y0) c.push_back(k);
  }
  return c;
}

class Blender {
 public:
  // `coarse` (may be null: one stage): the coarse bands, blended once, at level `bands`, and
  // `coarse_layers` every layer's box means at that level.
  // `windows`: the layers' rows, moved down to each tile row before its tiles are blended.
  Blender(const std::vector<Layer>& layers, int bands, int tile, int64_t canvas_w, int64_t canvas_h,
          SampleType sample, const CoarseLevel* coarse,
          const std::vector<CoarseLayer>* coarse_layers, const LayerWindows* windows,
          bool blend_all)
      : layers_(layers),
        windows_(windows),
        blender_(MultiBandOptions{bands}),
        bands_(bands),
        halo_(BlendHaloAligned(bands)),
        block_(BlockSize(bands)),
        coarse_(coarse),
        coarse_layers_(coarse_layers),
        coarse_top_(coarse != nullptr ? coarse->top() : CoarseTop{}),
        tile_(tile),
        canvas_w_(canvas_w),
        canvas_h_(canvas_h),
        sample_(sample),
        blend_all_(blend_all) {}

  // Blocks sorted into single-owner and blended ones: on the 2^bands grid, so a blended
  // rectangle of them needs only the aligned halo.
  static int BlockSize(int bands) { return std::max(64, 1 << bands); }

  // Blends tile (tx, ty) into `out`: its tw x th pixels (RGBA in the output sample type), rows
  // `stride` bytes apart. Every one of them is written (transparent black where no layer is
  // valid), nothing past them: a caller writing a padded tile zeroes the padding.
  Status BlendTile(int64_t tx, int64_t ty, uint8_t* out, int64_t stride, TileWork& work) const;

  static int64_t WorkBytes(int tile, int halo, int bands, int candidates, SampleType sample) {
    const int64_t r = tile + 2 * int64_t{halo};
    const int64_t px = r * r;
    return MultiBandBlender::ScratchBytes(static_cast<int>(r), static_cast<int>(r), tile, tile,
                                          bands) +
           // Per candidate its validity (its samples are read in place in the windows);
           // owners, cells, weights, colour; the tile's output as floats and samples.
           candidates * px + candidates * r * 8 + px * 2 + px / 4 + px * 4 + px * 12 +
           int64_t{tile} * tile * 16 +
           int64_t{tile} * tile * 4 * BytesPerSample(sample) + 64 * r +
           // The single-owner runs' correction: 3 floats per pixel and node of a block row.
           int64_t{tile} * BlockSize(bands) * 12 * 2 + int64_t{tile} * 4;
  }

 private:
  // Reads the candidate's samples (colour and alpha, in the file's own type: no conversion in
  // OpenImageIO) over the part of the region its rectangle covers, and its validity (alpha
  // at least half) over the whole region.
  Status ReadLayer(int k, int64_t x0, int64_t y0, int64_t rw, int64_t rh,
                   TileWork::Candidate* out) const;
  // Colour as floats in [0, 1] over region pixels [lx0, lx1) x [ly0, ly1) (inside the
  // candidate's rectangle); the rest of `rgb` is left as it is (the blender reads colour only
  // where the layer is valid).
  void ToFloat(const Layer& l, const TileWork::Candidate& in, int64_t x0, int64_t y0, int64_t rw,
               int64_t lx0, int64_t ly0, int64_t lx1, int64_t ly1, float* rgb) const;
  // Tile pixels [px0, px0 + w) x [py0, py0 + h) of the tile at canvas (tile_x, tile_y), every
  // one within the aligned halo owned by layer `k` (candidate `in`): its pixels plus the
  // coarse correction, straight into the tile's output (work.out).
  void WriteAlone(int k, const TileWork::Candidate& in, int64_t tile_x, int64_t tile_y, int64_t px0,
                  int64_t py0, int64_t w, int64_t h, TileWork& work) const;
  // Blended colour and coverage to `n` output pixels (RGB rounded, alpha = coverage).
  void StoreRow(const float* rgb, const float* alpha, int64_t n, uint8_t* out) const;

  const std::vector<Layer>& layers_;
  const LayerWindows* windows_;
  MultiBandBlender blender_;
  int bands_;
  int halo_;
  int block_;
  const CoarseLevel* coarse_;
  const std::vector<CoarseLayer>* coarse_layers_;
  CoarseTop coarse_top_;
  int tile_;
  int64_t canvas_w_, canvas_h_;
  SampleType sample_;
  bool blend_all_;  // no single-owner shortcut (--blend-all: for checks)

 public:
  // Blocks so far: single-owner (pixels plus correction), blended, and empty.
  mutable std::atomic<int64_t> blocks_alone_{0}, blocks_blended_{0}, blocks_empty_{0};
};

namespace {

// One row of colour samples (kChannels per pixel: RGB or grey, then alpha) as floats in
// [0, 1], 3 per pixel (grey repeated).
template <typename In, int kChannels>
void ToFloatRow(const In* __restrict px, float scale, int64_t n, float* __restrict o) {
  constexpr int kG = kChannels == 2 ? 0 : 1, kB = kChannels == 2 ? 0 : 2;
  for (int64_t x = 0; x < n; ++x) {
    const In* p = px + x * kChannels;
    o[3 * x] = p[0] * scale;
    o[3 * x + 1] = p[kG] * scale;
    o[3 * x + 2] = p[kB] * scale;
  }
}

// One row's validity: alpha (the last of kChannels samples) at least half its range.
template <typename In, int kChannels>
void ValidRow(const In* __restrict px, int64_t n, uint8_t* __restrict valid) {
  constexpr In kHalf = sizeof(In) == 1 ? 128 : 32768;
  for (int64_t x = 0; x < n; ++x) valid[x] = px[x * kChannels + kChannels - 1] >= kHalf ? 1 : 0;
}

// The validity of a row of `n` pixels (8 or 16-bit, RGBA or grey + alpha, as stored).
void RowValidity(const uint8_t* row, bool sixteen, int channels, int64_t n, uint8_t* valid) {
  if (sixteen) {
    const auto* px = reinterpret_cast<const uint16_t*>(row);
    if (channels == 4) {
      ValidRow<uint16_t, 4>(px, n, valid);
    } else {
      ValidRow<uint16_t, 2>(px, n, valid);
    }
  } else if (channels == 4) {
    ValidRow<uint8_t, 4>(row, n, valid);
  } else {
    ValidRow<uint8_t, 2>(row, n, valid);
  }
}

}  // namespace

Status Blender::ReadLayer(int k, int64_t x0, int64_t y0, int64_t rw, int64_t rh,
                          TileWork::Candidate* out) const {
  const Layer& l = layers_[static_cast<size_t>(k)];
  out->valid.assign(static_cast<size_t>(rw * rh), 0);
  out->ix0 = std::max(x0, l.x0()), out->iy0 = std::max(y0, l.y0());
  out->ix1 = std::min(x0 + rw, l.x1()), out->iy1 = std::min(y0 + rh, l.y1());
  const int64_t iw = out->ix1 - out->ix0, ih = out->iy1 - out->iy0;
  if (iw <= 0 || ih <= 0) return Status::Ok();
  const int channels = l.place.alpha_channel + 1;
  const bool sixteen = l.place.bits_per_sample == 16;
  out->pixel_bytes = channels * (sixteen ? 2 : 1);
  out->stride = windows_->stride(k);
  out->px = windows_->Pixel(k, out->ix0, out->iy0);
  for (int64_t y = 0; y < ih; ++y) {
    RowValidity(out->px + y * out->stride, sixteen, channels, iw,
                out->valid.data() + (out->iy0 - y0 + y) * rw + (out->ix0 - x0));
  }
  return Status::Ok();
}

void Blender::ToFloat(const Layer& l, const TileWork::Candidate& in, int64_t x0, int64_t y0,
                      int64_t rw, int64_t lx0, int64_t ly0, int64_t lx1, int64_t ly1,
                      float* rgb) const {
  const int channels = l.place.alpha_channel + 1;
  const bool sixteen = l.place.bits_per_sample == 16;
  const float scale = sixteen ? 1.0f / 65535.0f : 1.0f / 255.0f;
  for (int64_t y = ly0; y < ly1; ++y) {
    float* o = rgb + (y * rw + lx0) * 3;
    const uint8_t* first = in.at(x0 + lx0, y0 + y);
    const int64_t n = lx1 - lx0;
    if (sixteen) {
      const auto* px = reinterpret_cast<const uint16_t*>(first);
      if (channels == 4) {
        ToFloatRow<uint16_t, 4>(px, scale, n, o);
      } else {
        ToFloatRow<uint16_t, 2>(px, scale, n, o);
      }
    } else if (channels == 4) {
      ToFloatRow<uint8_t, 4>(first, scale, n, o);
    } else {
      ToFloatRow<uint8_t, 2>(first, scale, n, o);
    }
  }
}

namespace {

// One row of a single-owner run: the layer's samples (kChannels per pixel, colour then alpha)
// as floats plus the correction, rounded to the output's samples, alpha full. The same
// arithmetic as ToFloat, Session::Finish after AddAlone and StoreRow, so the same bits.
template <typename In, typename Out, int kChannels>
void AloneRow(const In* __restrict px, float scale, const float* __restrict cr,
              const float* __restrict cg, const float* __restrict cb, int64_t n,
              Out* __restrict out) {
  constexpr float kMax = sizeof(Out) == 1 ? 255.0f : 65535.0f;
  constexpr int kG = kChannels == 2 ? 0 : 1, kB = kChannels == 2 ? 0 : 2;
  for (int64_t x = 0; x < n; ++x) {
    const In* p = px + x * kChannels;
    const float r = std::clamp(p[0] * scale + cr[x], 0.0f, 1.0f);
    const float g = std::clamp(p[kG] * scale + cg[x], 0.0f, 1.0f);
    const float b = std::clamp(p[kB] * scale + cb[x], 0.0f, 1.0f);
    out[4 * x] = static_cast<Out>(r * kMax + 0.5f);
    out[4 * x + 1] = static_cast<Out>(g * kMax + 0.5f);
    out[4 * x + 2] = static_cast<Out>(b * kMax + 0.5f);
    out[4 * x + 3] = static_cast<Out>(kMax);
  }
}

template <typename In, typename Out>
void AloneRowFor(int channels, const In* px, float scale, const float* cr, const float* cg,
                 const float* cb, int64_t n, Out* out) {
  if (channels == 4) {
    AloneRow<In, Out, 4>(px, scale, cr, cg, cb, n, out);
  } else {
    AloneRow<In, Out, 2>(px, scale, cr, cg, cb, n, out);
  }
}

}  // namespace

void Blender::WriteAlone(int k, const TileWork::Candidate& in, int64_t tile_x, int64_t tile_y,
                         int64_t px0, int64_t py0, int64_t w, int64_t h, TileWork& work) const {
  const Layer& l = layers_[k];
  const bool corrected = coarse_ != nullptr;
  if (corrected) {
    work.expansion.Prepare(bands_, tile_x + px0, tile_y + py0, static_cast<int>(w),
                           static_cast<int>(h));
    FillAloneTop(*coarse_, (*coarse_layers_)[k], &work.expansion);
    work.expansion.Run();
  } else {
    work.zeros.assign(static_cast<size_t>(w), 0.0f);  // one stage: the pixels themselves
  }
  const int channels = l.place.alpha_channel + 1;
  const bool sixteen = l.place.bits_per_sample == 16;
  const float scale = sixteen ? 1.0f / 65535.0f : 1.0f / 255.0f;
  const int out_bytes = BytesPerSample(sample_);
  for (int64_t y = 0; y < h; ++y) {
    const float* cr = corrected ? work.expansion.row(0, static_cast<int>(y)) : work.zeros.data();
    const float* cg = corrected ? work.expansion.row(1, static_cast<int>(y)) : work.zeros.data();
    const float* cb = corrected ? work.expansion.row(2, static_cast<int>(y)) : work.zeros.data();
    const uint8_t* first = in.at(tile_x + px0, tile_y + py0 + y);
    uint8_t* out = work.out + (py0 + y) * work.out_stride + px0 * 4 * out_bytes;
    if (sixteen) {
      const auto* px = reinterpret_cast<const uint16_t*>(first);
      if (out_bytes == 2) {
        AloneRowFor(channels, px, scale, cr, cg, cb, w, reinterpret_cast<uint16_t*>(out));
      } else {
        AloneRowFor(channels, px, scale, cr, cg, cb, w, out);
      }
    } else {
      const uint8_t* px = first;
      if (out_bytes == 2) {
        AloneRowFor(channels, px, scale, cr, cg, cb, w, reinterpret_cast<uint16_t*>(out));
      } else {
        AloneRowFor(channels, px, scale, cr, cg, cb, w, out);
      }
    }
  }
}

void Blender::StoreRow(const float* rgb, const float* alpha, int64_t n, uint8_t* out) const {
  if (sample_ == SampleType::kUint16) {
    auto* p = reinterpret_cast<uint16_t*>(out);
    for (int64_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        const float v = std::clamp(rgb[i * 3 + k], 0.0f, 1.0f);
        p[i * 4 + k] = static_cast<uint16_t>(v * 65535.0f + 0.5f);
      }
      p[i * 4 + 3] = alpha[i] > 0.5f ? 65535 : 0;
    }
  } else {
    for (int64_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        const float v = std::clamp(rgb[i * 3 + k], 0.0f, 1.0f);
        out[i * 4 + k] = static_cast<uint8_t>(v * 255.0f + 0.5f);
      }
      out[i * 4 + 3] = alpha[i] > 0.5f ? 255 : 0;
    }
  }
}

Status Blender::BlendTile(int64_t tx, int64_t ty, uint8_t* out, int64_t stride,
                          TileWork& work) const {
  int64_t x0, y0, x1, y1;
  TileRegion(tx, ty, tile_, halo_, canvas_w_, canvas_h_, &x0, &y0, &x1, &y1);
  const int64_t rw = x1 - x0, rh = y1 - y0;
  const int64_t ox = tx * tile_ - x0, oy = ty * tile_ - y0;  // the tile inside the region
  const int64_t tw = std::min<int64_t>(tile_, canvas_w_ - tx * tile_);
  const int64_t th = std::min<int64_t>(tile_, canvas_h_ - ty * tile_);
  const std::vector<int> cand = Candidates(layers_, x0, y0, x1, y1);
  if (cand.size() >= kEmpty) {
    return Status::Invalid("blend: more than 65532 layers overlap one tile");
  }
  const int bpp = 4 * BytesPerSample(sample_);
  work.out = out;
  work.out_stride = stride;
  // Tile pixels [x0, x1) x [y0, y1) transparent black. Only where nothing is covered: every
  // other block is written whole below (so the tile is not zeroed first, then overwritten).
  const auto zero = [&](int64_t zx0, int64_t zy0, int64_t zx1, int64_t zy1) {
    for (int64_t y = zy0; y < zy1; ++y) {
      std::memset(out + y * stride + zx0 * bpp, 0, static_cast<size_t>((zx1 - zx0) * bpp));
    }
  };
  if (cand.empty()) {
    zero(0, 0, tw, th);
    return Status::Ok();
  }

  // Validity of every candidate, then each pixel's owner: the valid layer deepest inside its
  // own footprint (ties to the earlier layer on the command line).
  if (work.cand.size() < cand.size()) work.cand.resize(cand.size());
  for (size_t c = 0; c < cand.size(); ++c) {
    SOFFIT_RETURN_IF_ERROR(ReadLayer(cand[c], x0, y0, rw, rh, &work.cand[c]));
  }
  work.owner.assign(static_cast<size_t>(rw * rh), kNoOwner);
  work.best.resize(static_cast<size_t>(rw));
  work.dist.resize(static_cast<size_t>(rw));
  // Each candidate's cell and fraction per region column, the same for every row: bilinear in
  // the cell grid, cell centres at layer pixel (i + 0.5) * scale - 0.5, the grid's index i + 1
  // (one border cell).
  work.cell_x.resize(cand.size() * static_cast<size_t>(rw));
  work.frac_x.resize(cand.size() * static_cast<size_t>(rw));
  for (size_t c = 0; c < cand.size(); ++c) {
    const Layer& l = layers_[cand[c]];
    const DistanceField& df = l.dist;
    const float inv = 1.0f / df.scale;
    const int64_t lx0 = std::max<int64_t>(0, l.x0() - x0), lx1 = std::min(rw, l.x1() - x0);
    int* cells = work.cell_x.data() + c * rw;
    float* fracs = work.frac_x.data() + c * rw;
    for (int64_t x = lx0; x < lx1; ++x) {
      const float gx = (x0 + x - l.x0() + 0.5f) * inv - 0.5f + 1.0f;
      cells[x] = std::clamp(static_cast<int>(gx), 0, df.cells_x - 2);
      fracs[x] = std::clamp(gx - cells[x], 0.0f, 1.0f);
    }
  }
  bool any_owner = false;
  work.count.resize(static_cast<size_t>(rw));
  for (int64_t y = 0; y < rh; ++y) {
    std::fill(work.best.begin(), work.best.end(), -1.0f);
    uint16_t* own = &work.owner[static_cast<size_t>(y * rw)];
    // How many layers are valid at each pixel: where only one is, it owns the pixel without
    // any distance (most of a mosaic), so distances are interpolated only in overlaps.
    uint8_t* __restrict count = work.count.data();
    std::fill_n(count, rw, uint8_t{0});
    for (size_t c = 0; c < cand.size(); ++c) {
      const uint8_t* __restrict valid = &work.cand[c].valid[static_cast<size_t>(y * rw)];
      for (int64_t x = 0; x < rw; ++x)
        count[x] = static_cast<uint8_t>(std::min(count[x] + valid[x], 2));
    }
    for (size_t c = 0; c < cand.size(); ++c) {
      const Layer& l = layers_[cand[c]];
      const int64_t v = y0 + y - l.y0();
      if (v < 0 || v >= l.place.height) continue;
      const int64_t lx0 = std::max<int64_t>(0, l.x0() - x0), lx1 = std::min(rw, l.x1() - x0);
      const uint8_t* valid = &work.cand[c].valid[static_cast<size_t>(y * rw)];
      uint8_t shared = 0;  // a byte, not a bool, so the loop vectorises
      for (int64_t x = lx0; x < lx1; ++x)
        shared |= static_cast<uint8_t>(valid[x] & (count[x] >> 1));
      const uint16_t me = static_cast<uint16_t>(c);
      const auto take_valid = [&](int64_t a, int64_t b) {
        for (int64_t x = a; x < b; ++x) own[x] = valid[x] ? me : own[x];
      };
      if (shared == 0) {
        take_valid(lx0, lx1);
        continue;
      }
      // Distances only over the span where another layer is valid too; elsewhere this
      // layer is alone.
      int64_t s0 = lx0, s1 = lx1;
      while ((valid[s0] & (count[s0] >> 1)) == 0) ++s0;
      while ((valid[s1 - 1] & (count[s1 - 1] >> 1)) == 0) --s1;
      take_valid(lx0, s0);
      take_valid(s1, lx1);
      const DistanceField& df = l.dist;
      const float inv = 1.0f / df.scale;
      const float gy = (v + 0.5f) * inv - 0.5f + 1.0f;
      const int cy = std::clamp(static_cast<int>(std::floor(gy)), 0, df.cells_y - 2);
      const float fy = std::clamp(gy - cy, 0.0f, 1.0f);
      const int* __restrict cells = work.cell_x.data() + c * rw;
      const float* __restrict fracs = work.frac_x.data() + c * rw;
      const int c0 = cells[s0], c1 = cells[s1 - 1] + 2;  // the cells the span reads
      work.dist_row.resize(static_cast<size_t>(df.cells_x));
      for (int i = c0; i < c1; ++i) {
        work.dist_row[i] = df.at(i, cy) + fy * (df.at(i, cy + 1) - df.at(i, cy));
      }
      const float* __restrict drow = work.dist_row.data();
      float* __restrict best = work.best.data();
      float* __restrict dist = work.dist.data();
      // The distances first (a gather, which stays scalar), then the choice, branch-free so
      // that it vectorises: a pixel only this layer covers is taken whatever its distance
      // (its `best` is then never compared: no other candidate is valid there).
      for (int64_t x = s0; x < s1; ++x) {
        const int cx = cells[x];
        dist[x] = drow[cx] + fracs[x] * (drow[cx + 1] - drow[cx]);
      }
      for (int64_t x = s0; x < s1; ++x) {
        // Bitwise, not short-circuit: every load unconditional.
        const bool take = (valid[x] != 0) & ((count[x] == 1) | (dist[x] > best[x]));
        best[x] = take ? dist[x] : best[x];
        own[x] = take ? me : own[x];
      }
    }
    // Whether any pixel has an owner (kNoOwner is all ones, so the AND stays so only where
    // none has).
    uint16_t none = kNoOwner;
    for (int64_t x = 0; x < rw; ++x) none &= own[x];
    any_owner |= none != kNoOwner;
  }
  if (!any_owner) {
    zero(0, 0, tw, th);
    return Status::Ok();
  }

  // Blocks of `block_` pixels on the canvas's grid. A block whose every pixel within the
  // aligned halo (all it depends on) belongs to one layer gets that layer's pixels plus the
  // coarse correction: there every band below the top is that layer's alone and telescopes
  // (Session::AddAlone; one stage: its pixels). Only the others, near seams and the union's
  // edges, are blended. The test reads owners only, which are pointwise, so every tiling
  // sorts a block the same way.
  // Owners summarised per cell of `cell` pixels along each row (the owner, or kMixed): every
  // block edge and halo edge inside the region lies on that grid (multiples of 2^bands from
  // the region's origin, or at its far edge), so the blocks are sorted from cells alone.
  const int cell = std::min(8, 1 << bands_);
  const int64_t ncx = (rw + cell - 1) / cell;
  work.cells.resize(static_cast<size_t>(rh * ncx));
  for (int64_t y = 0; y < rh; ++y) {
    const uint16_t* __restrict own = &work.owner[static_cast<size_t>(y * rw)];
    uint16_t* __restrict cells = &work.cells[static_cast<size_t>(y * ncx)];
    int64_t c = 0;
    if (cell == 8) {
      // Whole cells of 8 with a fixed trip count, which the compiler turns into vectors.
      for (; (c + 1) * 8 <= rw; ++c) {
        const uint16_t* __restrict o = own + c * 8;
        uint16_t differs = 0;
        for (int x = 1; x < 8; ++x) differs |= static_cast<uint16_t>(o[x] ^ o[0]);
        cells[c] = differs != 0 ? kMixed : o[0];
      }
    }
    for (; c < ncx; ++c) {
      const int64_t a = c * cell, b = std::min<int64_t>(a + cell, rw);
      const uint16_t k = own[a];
      uint32_t differs = 0;
      for (int64_t x = a + 1; x < b; ++x) differs |= static_cast<uint32_t>(own[x] ^ k);
      cells[c] = differs != 0 ? kMixed : k;
    }
  }
  // All cells of region rows [y0, y1), columns [x0, x1) (on the cell grid, or x1 at the
  // region's edge) equal to `k`.
  const auto all_cells = [&](int64_t cx0, int64_t cy0, int64_t cx1, int64_t cy1, uint16_t k) {
    const int64_t c0 = cx0 / cell, c1 = (cx1 + cell - 1) / cell;
    for (int64_t y = cy0; y < cy1; ++y) {
      const uint16_t* __restrict cells = &work.cells[static_cast<size_t>(y * ncx)];
      uint32_t differs = 0;
      for (int64_t c = c0; c < c1; ++c) differs |= static_cast<uint32_t>(cells[c] ^ k);
      if (differs != 0) return false;
    }
    return true;
  };
  const int64_t nbx = (tw + block_ - 1) / block_, nby = (th + block_ - 1) / block_;
  work.block_owner.assign(static_cast<size_t>(nbx * nby), kMixed);
  for (int64_t by = 0; by < nby; ++by) {
    for (int64_t bx = 0; bx < nbx; ++bx) {
      const int64_t bx0 = ox + bx * block_, by0 = oy + by * block_;
      const int64_t bx1 = std::min(bx0 + block_, ox + tw), by1 = std::min(by0 + block_, oy + th);
      uint16_t& state = work.block_owner[static_cast<size_t>(by * nbx + bx)];
      const int64_t dx0 = bx0 - halo_, dy0 = by0 - halo_, dx1 = bx1 + halo_, dy1 = by1 + halo_;
      if (!blend_all_ && dx0 >= 0 && dy0 >= 0 && dx1 <= rw && dy1 <= rh) {
        const uint16_t k = work.cells[static_cast<size_t>(dy0 * ncx + dx0 / cell)];
        if (k < kEmpty && all_cells(dx0, dy0, dx1, dy1, k)) {
          state = k;
          continue;
        }
      }
      // Nothing covered in the block itself: transparent black, as a blend gives.
      if (all_cells(bx0, by0, bx1, by1, kNoOwner)) {
        state = kEmpty;
        zero(bx * block_, by * block_, bx1 - ox, by1 - oy);
      }
    }
  }

  for (uint16_t b : work.block_owner) {
    (b == kMixed   ? blocks_blended_
     : b == kEmpty ? blocks_empty_
                   : blocks_alone_)
        .fetch_add(1, std::memory_order_relaxed);
  }
  // Single-owner runs along each block row.
  for (int64_t by = 0; by < nby; ++by) {
    for (int64_t bx = 0; bx < nbx;) {
      const uint16_t k = work.block_owner[static_cast<size_t>(by * nbx + bx)];
      int64_t e = bx + 1;
      while (e < nbx && work.block_owner[static_cast<size_t>(by * nbx + e)] == k) ++e;
      if (k < kEmpty) {
        const int64_t px0 = bx * block_, py0 = by * block_;
        const int64_t px1 = std::min(e * block_, tw), py1 = std::min(py0 + block_, th);
        WriteAlone(cand[k], work.cand[k], tx * tile_, ty * tile_, px0, py0, px1 - px0, py1 - py0,
                   work);
      }
      bx = e;
    }
  }

  // The mixed blocks, blended: as one rectangle, or one per block row or column, whichever
  // reads the fewest pixels with their halos.
  std::vector<Rect64>& rects = work.rects;
  rects.clear();
  {
    Rect64 hull{nbx, nby, -1, -1};
    std::vector<Rect64> rows, cols;
    for (int64_t by = 0; by < nby; ++by) {
      for (int64_t bx = 0; bx < nbx; ++bx) {
        if (work.block_owner[static_cast<size_t>(by * nbx + bx)] != kMixed) continue;
        hull = {std::min(hull.x0, bx), std::min(hull.y0, by), std::max(hull.x1, bx + 1),
                std::max(hull.y1, by + 1)};
        if (rows.empty() || rows.back().y0 != by) rows.push_back({bx, by, bx + 1, by + 1});
        rows.back().x1 = bx + 1;
      }
    }
    for (int64_t bx = 0; bx < nbx; ++bx) {
      for (int64_t by = 0; by < nby; ++by) {
        if (work.block_owner[static_cast<size_t>(by * nbx + bx)] != kMixed) continue;
        if (cols.empty() || cols.back().x0 != bx) cols.push_back({bx, by, bx + 1, by + 1});
        cols.back().y1 = by + 1;
      }
    }
    const auto cost = [&](const std::vector<Rect64>& rs) {
      int64_t n = 0;
      for (const Rect64& r : rs) {
        n += ((r.x1 - r.x0) * block_ + 2 * halo_) * ((r.y1 - r.y0) * block_ + 2 * halo_);
      }
      return n;
    };
    if (hull.x1 > hull.x0) {
      rects = {hull};
      if (cost(rows) < cost(rects)) rects = rows;
      if (cost(cols) < cost(rects)) rects = cols;
    }
  }
  for (const Rect64& r : rects) {
    // The blended rectangle in region pixels, and the sub-region it depends on (its origin
    // stays on the 2^bands grid: tile, block and halo are multiples of it).
    const int64_t px0 = ox + r.x0 * block_, py0 = oy + r.y0 * block_;
    const int64_t px1 = std::min(ox + r.x1 * block_, ox + tw);
    const int64_t py1 = std::min(oy + r.y1 * block_, oy + th);
    const int64_t sx0 = std::max<int64_t>(0, px0 - halo_), sy0 = std::max<int64_t>(0, py0 - halo_);
    const int64_t sx1 = std::min(rw, px1 + halo_), sy1 = std::min(rh, py1 + halo_);
    const int64_t pw = px1 - px0, ph = py1 - py0;
    MultiBandBlender::Session session(
        blender_, x0 + sx0, y0 + sy0, static_cast<int>(sx1 - sx0), static_cast<int>(sy1 - sy0),
        BlendRect{static_cast<int>(px0 - sx0), static_cast<int>(py0 - sy0), static_cast<int>(pw),
                  static_cast<int>(ph)},
        &work.scratch, coarse_ != nullptr ? &coarse_top_ : nullptr);
    // Which candidates own something in the sub-region: a layer that owns nothing adds
    // nothing (where it is valid some owner is too, so even the coverage is complete).
    std::vector<int64_t>& owned = work.owned;
    owned.assign(cand.size(), 0);
    for (int64_t y = sy0; y < sy1; ++y) {
      const uint16_t* own = &work.owner[static_cast<size_t>(y * rw)];
      for (int64_t x = sx0; x < sx1;) {
        const uint16_t o = own[x];
        int64_t e = x + 1;
        while (e < sx1 && own[e] == o) ++e;
        if (o != kNoOwner) owned[o] += e - x;
        x = e;
      }
    }
    work.weight.resize(static_cast<size_t>(rw * rh));
    work.rgb.resize(static_cast<size_t>(rw * rh * 3));
    for (size_t c = 0; c < cand.size(); ++c) {
      if (owned[c] == 0) continue;
      // Weights and colour only over the layer's rectangle inside the sub-region: the
      // blender reads them only where the layer is valid.
      const TileWork::Candidate& cd = work.cand[c];
      const int64_t lx0 = std::max(sx0, cd.ix0 - x0), lx1 = std::min(sx1, cd.ix1 - x0);
      const int64_t ly0 = std::max(sy0, cd.iy0 - y0), ly1 = std::min(sy1, cd.iy1 - y0);
      if (lx0 >= lx1 || ly0 >= ly1) continue;
      const uint16_t me = static_cast<uint16_t>(c);
      for (int64_t y = ly0; y < ly1; ++y) {
        const uint16_t* __restrict own = &work.owner[static_cast<size_t>(y * rw)];
        float* __restrict wt = &work.weight[static_cast<size_t>(y * rw)];
        for (int64_t x = lx0; x < lx1; ++x) wt[x] = own[x] == me ? 1.0f : 0.0f;
      }
      ToFloat(layers_[cand[c]], cd, x0, y0, rw, lx0, ly0, lx1, ly1, work.rgb.data());
      const size_t at = static_cast<size_t>(sy0 * rw + sx0);
      BlendLayer view{work.rgb.data() + at * 3, work.weight.data() + at,
                      work.cand[c].valid.data() + at, rw};
      // The first read's box means: the same sums over the same pixels (coarse_bands.h).
      if (coarse_ != nullptr) UseBoxMeans((*coarse_layers_)[cand[c]], &view);
      session.Add(view);
    }
    work.out_rgb.resize(static_cast<size_t>(pw * ph * 3));
    work.out_alpha.resize(static_cast<size_t>(pw * ph));
    session.Finish(work.out_rgb.data(), work.out_alpha.data());
    // Only the mixed blocks: the rest of the rectangle has been written above.
    for (int64_t by = r.y0; by < r.y1; ++by) {
      for (int64_t bx = r.x0; bx < r.x1; ++bx) {
        if (work.block_owner[static_cast<size_t>(by * nbx + bx)] != kMixed) continue;
        const int64_t qx0 = bx * block_, qy0 = by * block_;  // tile pixels
        const int64_t qx1 = std::min(qx0 + block_, tw), qy1 = std::min(qy0 + block_, th);
        for (int64_t y = qy0; y < qy1; ++y) {
          const int64_t src = (oy + y - py0) * pw + (ox + qx0 - px0);
          StoreRow(work.out_rgb.data() + src * 3, work.out_alpha.data() + src, qx1 - qx0,
                   work.out + y * work.out_stride + qx0 * bpp);
        }
      }
    }
  }
  return Status::Ok();
}

// Distance of canvas pixel (x, y) inside layer l's alpha border, as the tiles interpolate it.
float DistanceAt(const Layer& l, int64_t x, int64_t y) {
  const DistanceField& df = l.dist;
  const float inv = 1.0f / df.scale;
  const float gy = (y - l.y0() + 0.5f) * inv - 0.5f + 1.0f;
  const int cy = std::clamp(static_cast<int>(std::floor(gy)), 0, df.cells_y - 2);
  const float fy = std::clamp(gy - cy, 0.0f, 1.0f);
  const float gx = (x - l.x0() + 0.5f) * inv - 0.5f + 1.0f;
  const int cx = std::clamp(static_cast<int>(std::floor(gx)), 0, df.cells_x - 2);
  const float fx = std::clamp(gx - cx, 0.0f, 1.0f);
  const float d0 = df.at(cx, cy) + fy * (df.at(cx, cy + 1) - df.at(cx, cy));
  const float d1 = df.at(cx + 1, cy) + fy * (df.at(cx + 1, cy + 1) - df.at(cx + 1, cy));
  return d0 + fx * (d1 - d0);
}

// Every layer read once, before the tiles, band by band (in parallel over layers): its alpha
// into the distance field of the seams (cells of `scale` pixels) and, when `level` > 0 (two
// stages), its colour into its box means at that level (engine/blend/coarse_bands.h).
void ReadLayers(std::vector<Layer>& layers, const std::vector<LayerRowsSpec>& specs,
                const ImageReader& reader, int scale, int level, std::vector<CoarseLayer>* means) {
  means->assign(level > 0 ? layers.size() : 0, CoarseLayer{});
  Progress progress("layers", static_cast<int64_t>(layers.size()), "layers");
  tbb::parallel_for(size_t{0}, layers.size(), [&](size_t i) {
    Layer& l = layers[i];
    DistanceFieldBuilder field(l.place.width, l.place.height, scale);
    std::optional<CoarseLayerMeans> box;
    if (level > 0) box.emplace(l.x0(), l.y0(), l.place.width, l.place.height, level);
    const int channels = l.place.alpha_channel + 1;
    const bool sixteen = l.place.bits_per_sample == 16;
    // Bands of 256 rows: the ImageCache decodes untiled files in bands of that height.
    constexpr int64_t kBand = 256;
    // Not zeroed: every band is read into it before use.
    const std::unique_ptr<uint8_t[]> samples(
        new uint8_t[static_cast<size_t>(kBand * l.place.width * channels * (sixteen ? 2 : 1))]);
    std::vector<uint8_t> valid(static_cast<size_t>(l.place.width));
    LayerRowSource source(specs[i], reader);
    for (int64_t y0 = 0; y0 < l.place.height; y0 += kBand) {
      const int64_t rows = std::min<int64_t>(kBand, l.place.height - y0);
      ThrowIfError(source.Read(y0, rows, samples.get()));
      for (int64_t r = 0; r < rows; ++r) {
        // The same validity as the tiles' (Blender::ReadLayer).
        const uint8_t* row = samples.get() + r * l.place.width * channels * (sixteen ? 2 : 1);
        RowValidity(row, sixteen, channels, l.place.width, valid.data());
        field.AddRow(y0 + r, valid.data());
        // The samples' own sums: the same validity as RowValidity's.
        if (box) box->AddSamples(l.y0() + y0 + r, row, sixteen, channels);
      }
    }
    l.dist = field.Finish();
    if (box) (*means)[i] = box->Finish();
    progress.Advance();
  });
  progress.Finish();
}

// The coarse stage of a two-stage blend (engine/blend/coarse_bands.h), from the layers' box
// means at level `level` (ReadLayers): the owners of the nodes by the same nearest-feature
// rule as the pixels (the layer deepest inside its border at the node's pixel, among those
// with data in its box), then `bands` bands blended over the node canvas.
CoarseLevel CoarseStage(const std::vector<Layer>& layers, int level, int bands, int64_t canvas_w,
                        int64_t canvas_h, std::vector<CoarseLayer>* means) {
  std::vector<CoarseLayer>& coarse = *means;
  // Node owners: strictly deeper wins, so ties go to the earlier layer.
  const int64_t nodes_x = CoarseNodes(canvas_w, level), nodes_y = CoarseNodes(canvas_h, level);
  {  // the owners freed before the blend allocates its own arrays
    std::vector<int32_t> owner(static_cast<size_t>(nodes_x * nodes_y));
    // Row by row on all threads, each node's layers in their order (so any number of threads
    // picks the same owners).
    const auto rows_of = [&](const tbb::blocked_range<int64_t>& rows) {
      std::vector<float> best(static_cast<size_t>(nodes_x));
      for (int64_t ny = rows.begin(); ny < rows.end(); ++ny) {
        std::fill(best.begin(), best.end(), -1e30f);
        int32_t* own = owner.data() + ny * nodes_x;
        std::fill_n(own, nodes_x, -1);
        for (size_t i = 0; i < layers.size(); ++i) {
          const CoarseLayer& c = coarse[i];
          if (ny < c.node_y || ny >= c.node_y + c.nodes_h) continue;
          for (int64_t nx = std::max<int64_t>(0, c.node_x);
               nx < std::min(nodes_x, c.node_x + c.nodes_w); ++nx) {
            if (c.coverage_at(nx, ny) <= 0) continue;
            const float d = DistanceAt(layers[i], nx << level, ny << level);
            if (d > best[static_cast<size_t>(nx)]) {
              best[static_cast<size_t>(nx)] = d;
              own[nx] = static_cast<int32_t>(i);
            }
          }
        }
      }
    };
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, nodes_y, 8), rows_of);
    tbb::parallel_for(size_t{0}, layers.size(), [&](size_t i) {
      CoarseLayer& c = coarse[i];
      for (int64_t j = 0; j < c.nodes_h; ++j) {
        for (int64_t n = 0; n < c.nodes_w; ++n) {
          const int64_t nx = c.node_x + n, ny = c.node_y + j;
          const bool mine = nx >= 0 && ny >= 0 && nx < nodes_x && ny < nodes_y &&
                            owner[static_cast<size_t>(ny * nodes_x + nx)] == static_cast<int32_t>(i);
          c.weight[static_cast<size_t>(j * c.nodes_w + n)] = mine ? 1.0f : 0.0f;
        }
      }
    });
  }
  return BlendCoarseBands(nodes_x, nodes_y, level, bands, coarse, CoarseExtensionNodes(bands));
}

// The typical overlap between layers: the median, over pairs whose rectangles meet, of the
// narrow side of their intersection.
double TypicalOverlap(const std::vector<Layer>& layers) {
  std::vector<double> widths;
  for (size_t i = 0; i < layers.size(); ++i) {
    for (size_t j = i + 1; j < layers.size(); ++j) {
      const int64_t w =
          std::min(layers[i].x1(), layers[j].x1()) - std::max(layers[i].x0(), layers[j].x0());
      const int64_t h =
          std::min(layers[i].y1(), layers[j].y1()) - std::max(layers[i].y0(), layers[j].y0());
      if (w > 0 && h > 0) widths.push_back(static_cast<double>(std::min(w, h)));
    }
  }
  if (widths.empty()) return 0;
  std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
  return widths[widths.size() / 2];
}

// How a blend runs within a budget: the levels, the tiles and stripes, the seam grids' cells
// and the caches. A pure function of the layers, the options and the budget (the shares of
// the budget pick the coarse level, the stripes' width and the seam cells), so the smallest
// budget that runs is found by planning again (RunBlend).
struct BlendPlan {
  int tile_bands = 3;
  bool two_stage = false;
  int halo = 0, tile = 0;
  int64_t tiles_x = 0, tiles_y = 0;
  std::vector<std::pair<int64_t, int64_t>> bands_of_rows;  // per row of tiles, with the halo
  int64_t band_rows = 1;
  int64_t stripe_tiles = 0;                          // tile columns per stripe
  std::vector<std::pair<int64_t, int64_t>> stripes;  // canvas columns, with the halo
  int scale = 4;                                     // seam grid cells, pixels
  int cache_tile = 256;
  MemoryPlan memory;
  int64_t smallest = 0;  // the least budget this plan runs in
};

// The seam grids' bytes with cells of `s` pixels.
int64_t GridBytes(const std::vector<Layer>& layers, int s) {
  int64_t n = 0;
  for (const Layer& l : layers) {
    n += ((l.place.width + s - 1) / s + 2) * ((l.place.height + s - 1) / s + 2) * 4;
  }
  return n;
}

BlendPlan PlanBlend(const BlendArgs& a, const std::vector<Layer>& layers,
                    const std::vector<LayerRowsSpec>& specs, int bands, int64_t canvas_w,
                    int64_t canvas_h, const PyramidInfo& info, int threads, bool direct,
                    int64_t budget) {
  BlendPlan p;
  // Two stages when there are more bands than a tile blends: the tiles blend `tile_bands`,
  // the coarse canvas (level tile_bands) the rest, once.
  // The coarse stage holds its node canvas whole (about 55 bytes a node with the session's
  // accumulators, plus one layer's arrays) and every layer's nodes (20 bytes each, 12 of them
  // kept until the tiles are done), so on a large canvas the tiles take more bands: until the
  // coarse stage fits a quarter of the budget, and at most 2^22 nodes. Each step up divides
  // its bytes and its serial time by four and doubles the tiles' halo (on bench/blend's
  // 165-MP synth-long set at 512 MiB, 3 to 4 tile bands: 40.18 to 40.16 dB, the seam figure
  // unchanged, and faster).
  const auto coarse_bytes_at = [&](int f) {
    if (bands <= f) return int64_t{0};
    int64_t n = 0;
    std::vector<std::array<int64_t, 4>> rects;
    for (const Layer& l : layers) {
      const CoarseLayer shape = CoarseLayerShape(l.x0(), l.y0(), l.place.width, l.place.height, f);
      n += shape.nodes_w * shape.nodes_h * 20;
      rects.push_back({l.x0(), l.y0(), l.place.width, l.place.height});
    }
    return n + CoarseStageBytes(canvas_w, canvas_h, f, bands - f, rects);
  };
  int& tile_bands = p.tile_bands;
  tile_bands = a.tile_bands;
  while (
      tile_bands < 8 && tile_bands < bands &&
      (CoarseNodes(canvas_w, tile_bands) * CoarseNodes(canvas_h, tile_bands) > (int64_t{1} << 22) ||
       coarse_bytes_at(tile_bands) > budget / 4)) {
    ++tile_bands;
  }
  tile_bands = std::min(bands, tile_bands);
  p.two_stage = bands > tile_bands;
  if (bands - tile_bands > 10) {
    throw StatusError(Status::Invalid("--bands: at most " + std::to_string(tile_bands + 10) +
                                      " with --tile-bands " + std::to_string(tile_bands)));
  }
  // Tiles sit on the 2^tile_bands grid, and a tile's far edge is either on it or at the canvas
  // edge, so the aligned halo is enough.
  const int halo = p.halo = BlendHaloAligned(tile_bands);
  // The tile's origin and its halo's must stay on the 2^tile_bands grid.
  const int tile = p.tile = std::max(a.blend_tile, 1 << tile_bands) /
                            std::max(64, 1 << tile_bands) * std::max(64, 1 << tile_bands);

  const int64_t tiles_x = p.tiles_x = (canvas_w + tile - 1) / tile;
  const int64_t tiles_y = p.tiles_y = (canvas_h + tile - 1) / tile;
  std::vector<std::pair<int64_t, int64_t>>& bands_of_rows = p.bands_of_rows;
  int64_t& band_rows = p.band_rows;
  for (int64_t ty = 0; ty < tiles_y; ++ty) {
    const int64_t r0 = std::max<int64_t>(0, ty * tile - halo);
    const int64_t r1 = std::min<int64_t>(canvas_h, (ty + 1) * tile + halo);
    bands_of_rows.emplace_back(r0, r1);
    band_rows = std::max(band_rows, r1 - r0);
  }
  // Stripes of `n` tile columns: the canvas columns each one's tiles and their halo read.
  const auto stripes_of = [&](int64_t n) {
    std::vector<std::pair<int64_t, int64_t>> stripes;
    for (int64_t t0 = 0; t0 < tiles_x; t0 += n) {
      stripes.emplace_back(std::max<int64_t>(0, t0 * tile - halo),
                           std::min<int64_t>(canvas_w, (t0 + n) * tile + halo));
    }
    return stripes;
  };
  // The tiles go down the canvas a stripe at a time so that the layers' windows hold the
  // stripe's width of every layer a row of tiles meets, not the canvas's (a row of tiles
  // across a long strip meets dozens of layers): the widest stripe whose windows fit an
  // eighth of the budget, trying the whole width, then powers of two tiles (which keep the
  // pyramid's 2x2 reductions inside a stripe, so few cache tiles wait for the next one).
  // Each stripe reads its layers again (tools/blend_layer_rows.h), so wider is cheaper.
  // --blend-stripe: whole tiles (the tile may be wider than --blend-tile when the tiles take
  // more bands).
  int64_t& stripe_tiles = p.stripe_tiles;
  stripe_tiles =
      a.blend_stripe > 0 ? std::clamp<int64_t>(a.blend_stripe / tile, 1, tiles_x) : tiles_x;
  p.stripes = stripes_of(stripe_tiles);
  int64_t window_bytes = LayerWindows::PeakBytes(specs, p.stripes, bands_of_rows);
  while (a.blend_stripe == 0 && stripe_tiles > 1 && window_bytes > budget / 8) {
    int64_t pow2 = 1;
    while (pow2 * 2 < stripe_tiles) pow2 *= 2;
    stripe_tiles = pow2;
    p.stripes = stripes_of(stripe_tiles);
    window_bytes = LayerWindows::PeakBytes(specs, p.stripes, bands_of_rows);
  }

  // Memory: the distance grids (cells grow until the grids fit their share of the budget),
  // the layers' windows, each thread's tile work, then the plan's caches from what is left.
  // Cells finer than 8 pixels are worth a sixteenth of the budget, cells of 8 an eighth:
  // coarser cells move the seams off the exact nearest-feature ones (bench/blend's
  // synth-long at 512 MiB: seam figure 1.012 with cells of 16 px, 0.999 with 8).
  int& scale = p.scale;
  scale = 4;
  while (scale < 256 && GridBytes(layers, scale) > (scale >= 8 ? budget / 8 : budget / 16)) {
    scale *= 2;
  }
  size_t max_candidates = 1;
  for (int64_t ty = 0; ty < tiles_y; ++ty) {
    for (int64_t tx = 0; tx < tiles_x; ++tx) {
      int64_t x0, y0, x1, y1;
      TileRegion(tx, ty, tile, halo, canvas_w, canvas_h, &x0, &y0, &x1, &y1);
      max_candidates = std::max(max_candidates, Candidates(layers, x0, y0, x1, y1).size());
    }
  }
  const int64_t work_bytes =
      threads *
      Blender::WorkBytes(tile, halo, tile_bands, static_cast<int>(max_candidates), info.sample);
  // The coarse stage: every layer's nodes and what the stage itself holds (CoarseStageBytes;
  // the node owners before it are fewer bytes, freed before it starts).
  const int64_t coarse_bytes = coarse_bytes_at(tile_bands);
  const int64_t fixed = GridBytes(layers, scale) + window_bytes + work_bytes + coarse_bytes;
  // The libraries' fixed cost: the codec module's only where a layer needs OpenImageIO
  // (tools/memory_plan.h).
  const int64_t overhead = direct ? kCoreOverheadBytes : kFixedOverheadBytes;
  int& cache_tile = p.cache_tile;
  cache_tile = 256;
  while (cache_tile > 64 && tile % cache_tile != 0) cache_tile /= 2;
  const auto tile_bytes_of = [&](int ts) { return int64_t{ts} * ts * info.bytes_per_pixel(); };
  // A row of tiles in progress spans the stripe, not the canvas.
  const int64_t span_w = std::min(canvas_w, stripe_tiles * tile);
  while (cache_tile > 64) {
    const int64_t row = (span_w + cache_tile - 1) / cache_tile * tile_bytes_of(cache_tile);
    // A blend tile row spans tile / cache_tile cache rows; keep those, the pair being reduced
    // and the writers' backlog.
    const int64_t rows = 4 + 2 * (tile / cache_tile);
    if (rows * row <=
        PlanMemory(budget - fixed, tile_bytes_of(cache_tile), threads, overhead).tile_cache) {
      break;
    }
    cache_tile /= 2;
  }
  const int64_t cache_tile_bytes = tile_bytes_of(cache_tile);
  p.memory = PlanMemory(budget - fixed, cache_tile_bytes, threads, overhead);
  p.smallest =
      fixed + MinimumBudget(std::max<int64_t>(
                                PyramidBuilder::MinimumBudgetBytes(info, cache_tile, threads) +
                                    2 * (tile / cache_tile) *
                                        ((span_w + cache_tile - 1) / cache_tile) * cache_tile_bytes,
                                8 << 20),
                            cache_tile_bytes, threads, overhead);
  return p;
}

void RunBlend(const BlendArgs& a) {
  // A blend's large buffers (the coarse stage's node canvases, tens of megabytes, freed
  // before the tiles start; the windows; the tiles' scratch) stay in the heap rather than in
  // mappings of their own (tools/main.cpp sets 4 MiB for the other commands), and the heap is
  // not trimmed: the tiles then reuse the coarse stage's pages instead of faulting in fresh,
  // zeroed ones. On bench/blend's sets that halves the minor faults (6,000 to 3,300) and
  // takes about 0.05 s of system time, the peak unchanged. glibc's tunables, when set, win.
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") == nullptr) mallopt(M_MMAP_THRESHOLD, 64 << 20);
  if (std::getenv("MALLOC_TRIM_THRESHOLD_") == nullptr) mallopt(M_TRIM_THRESHOLD, 256 << 20);
  CheckOutputOptions(a.out);
  OutputOptions out = a.out;
  out.tiff_flat = a.flat;
  if (a.flat && !out.tiff()) {
    throw StatusError(Status::Invalid("--flat: only applies to the TIFF output (--format tiff)"));
  }
  const int64_t budget = ValueOrThrow(ParseByteSize(a.memory, "--memory"));
  const int threads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  if (a.bands > kMaxBands) {
    throw StatusError(Status::Invalid("--bands: at most " + std::to_string(kMaxBands)));
  }
  if (a.tile_bands < 1 || a.tile_bands > 8) {
    throw StatusError(
        Status::Invalid("--tile-bands: " + std::to_string(a.tile_bands) + " is outside 1..8"));
  }
  if (a.blend_tile < 64 || a.blend_tile % 64 != 0) {
    throw StatusError(Status::Invalid("--blend-tile: " + std::to_string(a.blend_tile) +
                                      " is not a multiple of 64 (at least 64)"));
  }

  // Layers and the canvas they span.
  std::vector<Layer> layers(a.layers.size());
  bool sixteen = false;
  int64_t canvas_w = 0, canvas_h = 0;
  for (size_t i = 0; i < a.layers.size(); ++i) {
    Layer& l = layers[i];
    l.path = a.layers[i];
    l.place = ValueOrThrow(ReadLayerPlacement(l.path));
    l.colour_channels = l.place.alpha_channel;
    sixteen = sixteen || l.place.bits_per_sample == 16;
    canvas_w = std::max({canvas_w, l.place.full_width, l.x1()});
    canvas_h = std::max({canvas_h, l.place.full_height, l.y1()});
  }
  // Without --bands, one stage: more bands spread exposure differences further (--bands
  // above --tile-bands, two stages, makes that cheap), but bands coarser than the overlaps
  // also mix each layer's normalised extrapolation past its footprint into its neighbours',
  // so identical layers stop reproducing the surface exactly (docs/blending.md).
  const int bands = a.bands >= 0
                        ? a.bands
                        : std::min(kMaxDefaultBands, BandsForOverlap(TypicalOverlap(layers) / 4));
  const std::filesystem::path base = OutputBase(a.output);
  std::error_code ec;
  if (!base.parent_path().empty()) std::filesystem::create_directories(base.parent_path(), ec);
  if (ec) {
    throw StatusError(Status::IoError(base.parent_path().string() +
                                      ": cannot create output folder: " + ec.message()));
  }

  PyramidInfo info;
  info.width = canvas_w;
  info.height = canvas_h;
  info.channels = 4;
  const bool lossless_tiff = !out.tiff() || out.compression != "jpeg";
  const bool png_dzi = !out.dzi() || out.dzi_format == "png";
  info.sample = sixteen && lossless_tiff && png_dzi ? SampleType::kUint16 : SampleType::kUint8;

  // The layers' rows, as the tile rows need them: each row of tiles with its halo.
  std::vector<LayerRowsSpec> specs(layers.size());
  for (size_t i = 0; i < layers.size(); ++i) {
    const Layer& l = layers[i];
    specs[i] = LayerRowsSpec{l.path,
                             l.x0(),
                             l.y0(),
                             l.place.width,
                             l.place.height,
                             l.place.alpha_channel + 1,
                             l.place.bits_per_sample == 16};
  }
  // The libraries' fixed cost: the codec module's only where a layer needs OpenImageIO
  // (tools/memory_plan.h).
  bool direct = true;
  for (const LayerRowsSpec& s : specs) direct = direct && LayerRowSource::ReadsDirectly(s);
  const auto plan_for = [&](int64_t b) {
    return PlanBlend(a, layers, specs, bands, canvas_w, canvas_h, info, threads, direct, b);
  };
  const BlendPlan bp = plan_for(budget);
  if (budget < bp.smallest) {
    // The least budget whose own plan runs: a smaller budget may plan a coarser level or
    // narrower stripes, so the least that runs can lie above this plan's.
    int64_t least = bp.smallest;
    for (int i = 0; i < 16; ++i) {
      const int64_t next = plan_for(least).smallest;
      if (next <= least) break;
      least = next;
    }
    throw StatusError(Status::Invalid(
        "--memory: " + a.memory + " is too small for " + std::to_string(threads) + " threads, " +
        std::to_string(bands) + " bands and --blend-tile " + std::to_string(a.blend_tile) +
        "; give at least " + FormatBytes(static_cast<double>(least)) +
        " (or fewer threads, bands or a smaller --blend-tile)"));
  }
  const int tile_bands = bp.tile_bands, halo = bp.halo, tile = bp.tile;
  const bool two_stage = bp.two_stage;
  const int64_t tiles_x = bp.tiles_x, tiles_y = bp.tiles_y, stripe_tiles = bp.stripe_tiles;
  const std::vector<std::pair<int64_t, int64_t>>& stripes = bp.stripes;
  const std::vector<std::pair<int64_t, int64_t>>& bands_of_rows = bp.bands_of_rows;
  const int cache_tile = bp.cache_tile, scale = bp.scale;
  const int64_t cache_tile_bytes = int64_t{cache_tile} * cache_tile * info.bytes_per_pixel();
  const MemoryPlan& plan = bp.memory;

  // Only layers libtiff cannot read by rows go through it (LayerRowSource).
  ImageReader reader(ImageReaderOptions{plan.image_cache, 256});
  const auto start = std::chrono::steady_clock::now();
  // The seams' distance fields and the coarse stage's box means, in one read of each layer.
  std::vector<CoarseLayer> coarse_layers;  // the single-owner blocks subtract their box means
  ReadLayers(layers, specs, reader, scale, two_stage ? tile_bands : 0, &coarse_layers);

  TileCacheOptions cache_options;
  cache_options.budget_bytes = plan.tile_cache;
  cache_options.store.scratch_dir =
      a.scratch.empty() ? base.parent_path() : std::filesystem::path(a.scratch);
  if (cache_options.store.scratch_dir.empty()) cache_options.store.scratch_dir = ".";
  cache_options.store.compression = TileCompression::kZstd;
  cache_options.return_freed = false;  // the heap is kept whole (RunBlend's first lines)
  std::unique_ptr<TileCache> cache = ValueOrThrow(TileCache::Create(cache_options));
  // The TIFF's level 0 goes into the file in the order the stripes make it.
  if (stripes.size() > 1) out.tiff_level0_stripe = stripe_tiles * tile;
  std::vector<std::unique_ptr<PyramidSink>> sinks = MakeSinks(base, out);
  std::vector<PyramidSink*> sink_ptrs;
  for (auto& s : sinks) sink_ptrs.push_back(s.get());
  PyramidBuilderOptions builder_options;
  builder_options.tile_size = cache_tile;
  std::unique_ptr<PyramidBuilder> builder =
      ValueOrThrow(PyramidBuilder::Create(cache.get(), info, sink_ptrs, builder_options));

  CoarseLevel coarse;
  if (two_stage) {
    coarse =
        CoarseStage(layers, tile_bands, bands - tile_bands, canvas_w, canvas_h, &coarse_layers);
    // The tiles read the box means only: the coverage and weights go before the tiles' own
    // buffers are allocated (8 of the 20 bytes per node: 6 MiB on either bench set).
    for (CoarseLayer& c : coarse_layers) {
      std::vector<float>().swap(c.coverage);
      std::vector<float>().swap(c.weight);
    }
  }
  LayerWindows windows(specs, reader, bp.band_rows);
  const Blender blender(layers, tile_bands, tile, canvas_w, canvas_h, info.sample,
                        two_stage ? &coarse : nullptr, &coarse_layers, &windows, a.blend_all);
  tbb::enumerable_thread_specific<TileWork> works;
  const int64_t total = tiles_x * tiles_y;
  Progress progress("blend", total, "tiles");
  const int64_t row_bytes = (info.width + cache_tile - 1) / cache_tile * cache_tile_bytes;
  const int64_t writer_band = std::max<int64_t>(
      out.tiff() ? out.tile_size : 0, out.dzi() ? out.dzi_tile_size + 2 * out.dzi_overlap : 0);
  const int64_t pending_rows = std::max(
      {int64_t{2} * tile, 2 * writer_band + tile, plan.tile_cache / row_bytes / 3 * cache_tile});
  // Stripe by stripe, row by row of tiles: the writers' backlog bounded, every layer's window
  // moved down to the row's tiles and their halo (each layer row read once per stripe, but
  // for the halo rows two tile rows share, which stay in the window), then the row's tiles on
  // all threads.
  for (size_t s = 0; s < stripes.size(); ++s) {
    const int64_t tx0 = static_cast<int64_t>(s) * stripe_tiles;
    const int64_t tx1 = std::min(tiles_x, tx0 + stripe_tiles);
    for (int64_t ty = 0; ty < tiles_y; ++ty) {
      ThrowIfError(builder->WaitForSinks(pending_rows));
      const auto [band0, band1] = bands_of_rows[static_cast<size_t>(ty)];
      ThrowIfError(windows.Advance(stripes[s].first, stripes[s].second, band0, band1));
      tbb::parallel_for(
          tbb::blocked_range<int64_t>(tx0, tx1, 1),
          [&](const tbb::blocked_range<int64_t>& r) {
            for (int64_t tx = r.begin(); tx < r.end(); ++tx) {
              TileWork& work = works.local();
              const int64_t x = tx * tile, y = ty * tile;
              const int64_t w = std::min<int64_t>(tile, canvas_w - x);
              const int64_t h = std::min<int64_t>(tile, canvas_h - y);
              const int64_t bpp = info.bytes_per_pixel();
              if (cache_tile == tile) {
                // Straight into the cache's tile (no copy): its padding past the canvas
                // zeroed, as the canvas keeps it.
                TileHandle t =
                    ValueOrThrow(builder->level0().AcquireTile(tx, ty, TileAccess::kOverwrite));
                uint8_t* px = reinterpret_cast<uint8_t*>(t.mutable_data());
                const int64_t stride = tile * bpp;
                ThrowIfError(blender.BlendTile(tx, ty, px, stride, work));
                for (int64_t r = 0; r < tile; ++r) {
                  const int64_t from = r < h ? w : 0;
                  if (from < tile) {
                    std::memset(px + r * stride + from * bpp, 0,
                                static_cast<size_t>((tile - from) * bpp));
                  }
                }
              } else {
                work.pixels.resize(static_cast<size_t>(w * h * bpp));
                ThrowIfError(blender.BlendTile(tx, ty, work.pixels.data(), w * bpp, work));
                ThrowIfError(builder->level0().Write(x, y, w, h, work.pixels.data()));
              }
              for (int64_t cy = y / cache_tile; cy * cache_tile < y + h; ++cy) {
                for (int64_t cx = x / cache_tile; cx * cache_tile < x + w; ++cx) {
                  ThrowIfError(builder->TileDone(cx, cy));
                }
              }
              progress.Advance();
            }
          },
          tbb::simple_partitioner());
    }
  }
  ThrowIfError(builder->Finish());
  progress.Finish();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  int64_t scratch_peak = 0;
  for (const TileWork& w : works) scratch_peak += w.scratch.bytes();
  const TileCacheStats stats = cache->stats();
  std::printf(
      "blend    %zu layers onto %lld x %lld px, %d bands (%d per tile, halo %d px%s), "
      "tiles of %d in %zu stripe%s of %lld px, %.1f megapixels/s\n",
      layers.size(), static_cast<long long>(canvas_w), static_cast<long long>(canvas_h), bands,
      tile_bands, halo,
      two_stage ? (", the rest on a " + std::to_string(coarse.nodes_x) + " x " +
                   std::to_string(coarse.nodes_y) + " coarse canvas")
                      .c_str()
                : "",
      tile, stripes.size(), stripes.size() == 1 ? "" : "s",
      static_cast<long long>(std::min(canvas_w, stripe_tiles * tile)),
      canvas_w * canvas_h / 1e6 / seconds);
  std::printf(
      "blocks   %lld of %d px: %lld single-owner (layer + coarse correction), %lld "
      "blended, %lld empty\n",
      static_cast<long long>(blender.blocks_alone_ + blender.blocks_blended_ +
                             blender.blocks_empty_),
      Blender::BlockSize(tile_bands), static_cast<long long>(blender.blocks_alone_),
      static_cast<long long>(blender.blocks_blended_),
      static_cast<long long>(blender.blocks_empty_));
  for (const auto& s : sinks) std::printf("wrote    %s\n", s->name().c_str());
  std::printf(
      "memory   peak RSS %s of --memory %s; tile cache peak %s of %s, spilled %s, image cache "
      "%s, layer windows %s, blend scratch %s, seam grids %s (cells of %d px)\n",
      FormatBytes(static_cast<double>(PeakRssBytes())).c_str(),
      FormatBytes(static_cast<double>(budget)).c_str(),
      FormatBytes(static_cast<double>(stats.peak_bytes)).c_str(),
      FormatBytes(static_cast<double>(plan.tile_cache)).c_str(),
      FormatBytes(static_cast<double>(stats.bytes_spilled)).c_str(),
      FormatBytes(static_cast<double>(plan.image_cache)).c_str(),
      FormatBytes(static_cast<double>(windows.peak_bytes())).c_str(),
      FormatBytes(static_cast<double>(scratch_peak)).c_str(),
      FormatBytes(static_cast<double>(GridBytes(layers, scale))).c_str(), scale);
}

}  // namespace

void AddBlendCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "blend",
      "Blend pre-warped RGBA layers (as nona writes them) multi-band into one image, like "
      "Enblend, in bounded memory");
  auto args = std::make_shared<BlendArgs>();
  args->out.formats = "tiff";
  args->out.compression = "deflate";
  cmd->add_option("LAYER", args->layers,
                  "Layers: 8/16-bit RGBA TIFFs placed by XPOSITION/YPOSITION tags")
      ->required();
  cmd->add_option("-o,--output", args->output, "Output base path: writes OUT.tif and/or OUT.dzi")
      ->required();
  cmd->add_option("--bands", args->bands,
                  "Pyramid bands (0: hard seams; default: from the layers' overlap, at most 7); "
                  "those above --tile-bands are blended once on a coarse canvas")
      ->check(CLI::Range(0, kMaxBands));
  cmd->add_option("--tile-bands", args->tile_bands,
                  "Bands blended per tile (the halo is 3 x 2^N pixels); more bands are "
                  "blended in a second, coarse stage")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  cmd->add_option("--memory", args->memory, "Memory budget for the whole run, e.g. 256MiB, 2GiB")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--blend-tile", args->blend_tile,
                  "Blend tile size in pixels (a multiple of 64; each is blended with its halo)")
      ->capture_default_str();
  cmd->add_option("--blend-stripe", args->blend_stripe,
                  "Canvas width in pixels the tiles go down at a time (whole blend tiles, at "
                  "least one; default: the widest whose layer windows fit an eighth of --memory)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--scratch", args->scratch,
                  "Folder for spilled tiles (default: the output's folder)");
  cmd->add_flag("--flat", args->flat, "Write a flat TIFF (level 0 only), as Enblend does");
  cmd->add_flag("--blend-all", args->blend_all,
                "Blend every block through the pyramids, also where one layer owns all it "
                "depends on (slower; the same image to one grey level: for checks)");
  AddOutputOptions(cmd, &args->out);
  cmd->callback([args, exit_code] {
    RunBlend(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
