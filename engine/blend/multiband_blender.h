// Multi-band (Burt-Adelson) blending of one canvas region: the pure function every canvas tile
// is blended by, in `soffit render` and `soffit blend` alike.
//
// Each layer is a warped image over the region with a seam weight (1 where the layer owns the
// pixel, 0 elsewhere; owners form a partition of the covered pixels) and a validity mask (where
// the layer has data at all). The result is
//     sum over bands b of  sum_k Lap_b(I_k) * G_b(w_k) / sum_k G_b(w_k)
// collapsed, where Lap_b is the layer's Laplacian pyramid and G_b the Gaussian pyramid of its
// seam weight: low frequencies blend over wide transitions, high ones over narrow ones, so
// seams vanish without ghosting.
//
// Tile independence: the pyramid grids are anchored to absolute canvas coordinates, so a
// region's origin must be a multiple of 2^bands (checked), and a pixel's result depends only
// on inputs within Halo(bands) pixels of it. A caller that blends a tile with at least that
// halo around it gets the same pixels whatever the tile size and wherever tile borders fall.
//
// Undefined pixels (valid == 0) never leak in: they are filled from their valid neighbours
// before the pyramids are built, so footprint edges get no dark fringe.
//
// Thread safety: Blend() is const and reentrant; per-call scratch only. Memory: about
// (layers + 2) x 4/3 x the region's pixel count x 4 floats of scratch per call.
// (The implementation needs less: ScratchBytes(); it keeps one layer's pyramid at a time and
// accumulates the blended bands, so scratch does not grow with the layer count.)
//
// Edges. Pixels outside the region count as invalid, exactly like pixels outside a footprint:
// every pyramid is a normalised one (Gaussian of the premultiplied layer over the Gaussian of
// its validity), so a result pixel never sees the region's or the canvas's edge as black. A
// region clipped to the canvas therefore gives the canvas-edge tiles the same pixels as any
// other tiling. Where only one layer has weight, the pyramids telescope and the output is that
// layer's pixels to float rounding.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "io/status.h"

namespace soffit {

struct BlendLayer {
  const float* rgb = nullptr;      // 3 floats per pixel, row-major, width x height
  const float* weight = nullptr;   // seam weight per pixel, in [0, 1]
  const uint8_t* valid = nullptr;  // 1 where the layer has data
  // Pixels from one row to the next in all three arrays (0: the width they cover), so a
  // session over part of a larger buffer reads it in place.
  int64_t stride = 0;
  // The part of the region the arrays cover, in region-local pixels: their first pixel is
  // (rect_x, rect_y), and they hold rect_w x rect_h pixels; the layer counts as invalid
  // everywhere else. rect_w = 0: the whole region. A layer that meets a small part of a large
  // region (the coarse stage's node canvas) so needs arrays of its own size only, and the
  // session reads nothing outside them. Add only: AddAlone takes the whole region.
  int rect_x = 0, rect_y = 0, rect_w = 0, rect_h = 0;
  // Instead of `weight` (left null): an owner per pixel, shared by all the layers of a blend,
  // the weight being 1 where owner == owner_id and 0 elsewhere. A renderer whose weights are
  // a partition so holds 4 bytes per pixel, not 4 per pixel and layer.
  const int32_t* owner = nullptr;
  int32_t owner_id = -1;
  // Two-stage sessions (CoarseTop): the layer's box means at the top level, when the caller
  // has them (soffit blend's first read: CoarseLayerMeans), so the session does not sum them
  // again. 3 floats per node over nodes [means_x, + means_w) x [means_y, + means_h) of the
  // canvas's grid, 0 where the layer has no valid pixel; null: computed from the pixels.
  // They must be the means of the very pixels given here (the same bits), which holds where
  // every node box the output needs lies inside the region (BlendHaloAligned).
  const float* means = nullptr;
  int64_t means_x = 0, means_y = 0, means_w = 0, means_h = 0;
  // The layer's weight at pixel k (k counted with the stride).
  float WeightAt(int64_t k) const {
    return weight != nullptr ? weight[k] : owner[k] == owner_id ? 1.0f : 0.0f;
  }
  bool complete() const {
    return rgb != nullptr && valid != nullptr && (weight != nullptr || owner != nullptr);
  }
};

struct MultiBandOptions {
  int bands = 5;  // pyramid levels below full resolution (0: plain weighted average)
  // The finest band's weight: the seam weight smoothed by one binomial (1 4 6 4 1)/16 pass
  // (true), or as given (false: the finest detail switches layers in one pixel). A 2-pixel
  // reach, within what a result pixel depends on anyway. Ignored at 0 bands (a cut).
  bool smooth_finest = true;
  Status Check() const;
};

// Bands for an overlap of `overlap_px` pixels: the coarsest band's transition (about
// 4 x 2^bands pixels) should fit in the overlap. At least 1, at most 10.
int BandsForOverlap(double overlap_px);

// Pixels of context a result pixel depends on, for `bands` bands.
int BlendHalo(int bands);
// The same for a whole output rectangle whose corners lie on the 2^bands grid (a canvas tile
// whose origin and size are multiples of 2^bands; a far edge at the region's edge may be
// anywhere): the collapse's spans then start aligned, and 3 x 2^bands is enough.
int BlendHaloAligned(int bands);

// A rectangle in region-local pixels (0,0 = the region's origin).
struct BlendRect {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

// The top level of a two-stage blend (engine/blend/coarse_bands.h): the bands from level
// `bands` down, blended once over the whole canvas at that level and collapsed to it. Node
// (i, j) is canvas pixel (i 2^bands, j 2^bands). A session given one computes its bands below
// that level as usual, takes its own top level G_bands as box means (BoxMeanNode) rather than
// as the Gaussian, so that a layer's bands telescope to it exactly, and collapses onto `rgb`
// instead of blending its top level. Nodes outside [0, nodes_x) x [0, nodes_y) read as 0.
struct CoarseTop {
  const float* rgb = nullptr;  // 3 floats per node, row-major, nodes_x per row
  int64_t nodes_x = 0;
  int64_t nodes_y = 0;
};

// The pixels the box mean of level-`level` node j (either axis) averages:
// [j 2^level - 2^(level - 1), j 2^level + 2^(level - 1)), centred on the node.
inline int64_t BoxMeanFirstPixel(int64_t node, int level) {
  return node * (int64_t{1} << level) - (int64_t{1} << level >> 1);
}
// The node whose box holds pixel `pixel` (either axis), for level >= 1.
inline int64_t BoxMeanNode(int64_t pixel, int level) {
  const int64_t shifted = pixel + (int64_t{1} << (level - 1));
  return shifted >= 0 ? shifted >> level : -((-shifted + (int64_t{1} << level) - 1) >> level);
}

// Scratch memory for blending: pyramid planes, accumulators and row buffers, grown to the
// largest region blended with it and then reused, so a thread that blends tile after tile
// allocates only on its first tiles. Owned by the caller (one per thread: not thread safe);
// Blend() without one makes one for the call.
class BlendScratch {
 public:
  BlendScratch();
  ~BlendScratch();
  BlendScratch(BlendScratch&&) noexcept;
  BlendScratch& operator=(BlendScratch&&) noexcept;
  int64_t bytes() const;  // held now
  void Release();         // frees everything (the next use grows it again)

 private:
  friend class MultiBandBlender;
  struct Arena;
  std::unique_ptr<Arena> arena_;
};

// The collapse of a two-stage blend's top level on its own: EXPAND applied `level` times to
// a plane of level-`level` nodes, onto a rectangle of canvas pixels. This is what a Session
// collapses after AddAlone (the layer's fine bands telescope away), computed without the
// session's level-0 planes; the same kernels in the same order, so the same bits as AddAlone.
// Node j of level l sits at canvas pixel j 2^l (the canvas's own grid, origin 0), so any
// rectangle gives every pixel the same value. Usage: Prepare(), fill top(c) (3 planar
// channels over the nodes top_x0() .. + top_width(), top_y0() .. + top_height()), Run(),
// read row(c, y). Memory: 3 floats per node of every level over the rectangle's reach (about
// 4 floats per output pixel, level 0 and a third more), reused across calls. Not thread safe
// (one per thread).
class TopExpansion {
 public:
  TopExpansion();
  ~TopExpansion();
  void Prepare(int level, int64_t x, int64_t y, int width, int height);
  int64_t top_x0() const;
  int64_t top_y0() const;
  int top_width() const;
  int top_height() const;
  float* top(int c);  // row-major, top_width() floats per row
  void Run();
  const float* row(int c, int y) const;  // output row y (0 .. height), width floats

 private:
  struct State;
  std::unique_ptr<State> state_;
};

class MultiBandBlender {
 public:
  explicit MultiBandBlender(const MultiBandOptions& options);  // throws StatusError if bad

  // The streaming form of Blend(), for callers that hold one layer's pixels at a time:
  // Begin(), then Add() once per layer (any order; the result does not depend on it beyond
  // float rounding), then Finish(). Only `out` (region-local, inside the region) is computed;
  // it depends on inputs within BlendHalo() of it, so a tile blended with that halo around
  // it needs out = the tile. Layer arrays cover the whole region (width x height, rows
  // BlendLayer::stride apart) and are not used after Add() returns. `scratch` must outlive the session and serve one session
  // at a time. Not thread safe (one session, one thread); sessions on distinct scratches run
  // in parallel.
  class Session {
   public:
    // `top` (may be null; borrowed for the session): a two-stage blend's coarse level, at
    // level `bands` of this blender (>= 1).
    // `max_layer_width` x `max_layer_height` (0 x 0: none): a bound on every Added layer's
    // valid box (checked), for a session over a region much larger than its layers (the
    // coarse stage's node canvas): one layer's pyramid is then held over its own boxes, not
    // the region, so the scratch is the accumulators' plus a layer's. One-stage only.
    Session(const MultiBandBlender& blender, int64_t origin_x, int64_t origin_y, int width,
            int height, BlendRect out, BlendScratch* scratch, const CoarseTop* top = nullptr,
            int max_layer_width = 0, int max_layer_height = 0);
    ~Session();
    Session(const Session&) = delete;
    Session& operator=(const Session&) = delete;

    void Add(const BlendLayer& layer);
    // Two-stage sessions only, instead of Add: `layer` is the only layer with weight near
    // the output and owns every covered pixel there. Its fine bands then telescope to the
    // layer itself, so the result is its pixels plus the collapse of (coarse stage - its box
    // means) from the top level: what Add would give, to float rounding, wherever the
    // layer's weight pyramid is non-zero, for a fraction of the work. Its colour array must
    // stay valid until Finish.
    void AddAlone(const BlendLayer& layer);
    // Writes out.width x out.height pixels: 3 floats each to `out_rgb` and the coverage to
    // `out_alpha` (may be null), rows `rgb_stride` / `alpha_stride` floats apart (0: packed).
    // Uncovered pixels get rgb 0.
    void Finish(float* out_rgb, float* out_alpha, int64_t rgb_stride = 0, int64_t alpha_stride = 0);

   private:
    struct State;
    std::unique_ptr<State> state_;
  };

  // Scratch a Session over a `width` x `height` region computing `out_width` x `out_height`
  // pixels needs (the bytes a BlendScratch grows to), for memory plans; with the session's
  // layer bound, if it has one.
  static int64_t ScratchBytes(int width, int height, int out_width, int out_height, int bands,
                              int max_layer_width = 0, int max_layer_height = 0);

  // Blends `layers` over the region [origin_x, origin_x + width) x [origin_y, ...), whose
  // origin must be a multiple of 2^bands. Writes 3 floats per pixel to `out_rgb` and the
  // coverage (1 where some layer is valid, else 0) to `out_alpha` (may be null). Allocates its
  // scratch for the call: tile after tile, use a Session with a BlendScratch kept between tiles.
  void Blend(int64_t origin_x, int64_t origin_y, int width, int height,
             const std::vector<BlendLayer>& layers, float* out_rgb, float* out_alpha) const;

  const MultiBandOptions& options() const { return options_; }

 private:
  MultiBandOptions options_;
};

}  // namespace soffit
