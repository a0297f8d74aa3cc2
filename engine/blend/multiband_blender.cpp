#include "engine/blend/multiband_blender.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "engine/check.h"

namespace soffit {
namespace {

constexpr int kMaxBands = 10;
// Divisions by a pyramid's validity or weight sum use max(value, kTiny): where the sum is 0
// the numerator is exactly 0 too (every term carries a zero factor), so the quotient is 0
// without a branch in the inner loops.
constexpr float kTiny = 1e-30f;

// Arithmetic shifts floor in C++20, for the negative node indices of a region's halo.
inline int FloorHalf(int v) { return v >> 1; }
inline int CeilHalf(int v) { return -((-v) >> 1); }

// A half-open range of node indices on one axis of one level, in region-local coordinates of
// that level (node j of level l sits at region-local pixel j * 2^l).
struct Span {
  int lo = 0;
  int hi = 0;
  int size() const { return hi > lo ? hi - lo : 0; }
  bool empty() const { return hi <= lo; }
};

Span Intersect(Span a, Span b) {
  Span s{std::max(a.lo, b.lo), std::min(a.hi, b.hi)};
  if (s.hi < s.lo) s.hi = s.lo;
  return s;
}
Span Hull(Span a, Span b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {std::min(a.lo, b.lo), std::max(a.hi, b.hi)};
}
// Coarse nodes m within |i - 2m| <= 2 of a fine node i of `s`: those an EXPAND onto `s` reads,
// and equally those whose REDUCE reads a node of `s` (both kernels reach two fine nodes).
Span Coarser(Span s) {
  if (s.empty()) return {};
  return {CeilHalf(s.lo - 2), FloorHalf(s.hi + 1) + 1};
}
// Fine nodes a REDUCE onto coarse span `s` reads.
Span ReduceSource(Span s) {
  if (s.empty()) return {};
  return {2 * s.lo - 2, 2 * s.hi + 1};
}

struct Rect {
  Span x, y;
  int64_t area() const { return int64_t{x.size()} * y.size(); }
  bool empty() const { return x.empty() || y.empty(); }
};
Rect Intersect(const Rect& a, const Rect& b) { return {Intersect(a.x, b.x), Intersect(a.y, b.y)}; }
Rect Hull(const Rect& a, const Rect& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {Hull(a.x, b.x), Hull(a.y, b.y)};
}
Rect Coarser(const Rect& r) { return r.empty() ? Rect{} : Rect{Coarser(r.x), Coarser(r.y)}; }
Rect ReduceSource(const Rect& r) {
  return r.empty() ? Rect{} : Rect{ReduceSource(r.x), ReduceSource(r.y)};
}

// One float plane stored over `store` (row-major, stride = store width), of which the part
// inside a separately tracked active rectangle holds data.
struct Plane {
  float* data = nullptr;
  Rect store;
  int stride = 0;
  int64_t capacity = 0;  // floats at `data`
  // Stores the plane over `r` from now on (a bounded session's per-layer planes).
  void Anchor(const Rect& r) {
    SOFFIT_CHECK(r.area() <= capacity, "blend plane of " << r.area() << " nodes, room for "
                                                         << capacity);
    store = r;
    stride = r.x.size();
  }
  float* at(int x, int y) const {
    return data + static_cast<int64_t>(y - store.y.lo) * stride + (x - store.x.lo);
  }
};

// The spans one session works over, per level: Q (needed by the collapse towards `out`) and
// P (needed by the reductions that feed Q). Both follow from `out` alone, so every tile computes
// the same node values wherever its borders fall.
struct Geometry {
  int levels = 1;  // bands + 1
  Rect region;     // level 0: [0, width) x [0, height)
  Rect q[kMaxBands + 1];
  Rect p[kMaxBands + 1];
  int max_row = 0;  // widest row any buffer needs, padding included
  // Nodes of one layer's planes per level: N, a, w over p[l] and G over q[l], or in a session
  // bounded by the layers' size (Session's max_layer_*) what their active boxes can reach.
  int64_t layer_nodes[kMaxBands + 1] = {};
  int64_t gauss_nodes[kMaxBands + 1] = {};
};

// The most nodes Coarser() gives for a span of `n` nodes, wherever it starts (it depends on
// the start's parity only).
int CoarserBound(int n) {
  if (n <= 0) return 0;
  return std::max(Coarser(Span{0, n}).size(), Coarser(Span{1, 1 + n}).size());
}

// Bounds the per-layer planes of `g` to layers whose valid pixels fit in `w` x `h`.
void BoundLayers(Geometry* g, int w, int h) {
  for (int l = 0; l < g->levels; ++l) {
    if (l > 0) w = CoarserBound(w), h = CoarserBound(h);
    const int64_t box = int64_t{w} * h;
    g->layer_nodes[l] = std::min(g->layer_nodes[l], box);
    g->gauss_nodes[l] = std::min(g->gauss_nodes[l], box);
  }
}

// The widest row (padding included) and one layer's plane sizes, from the spans.
void SizePlanes(Geometry* g) {
  g->max_row = 0;
  for (int l = 0; l < g->levels; ++l) {
    g->max_row = std::max({g->max_row, g->p[l].x.size(), g->q[l].x.size()});
    g->layer_nodes[l] = g->p[l].area();
    g->gauss_nodes[l] = g->q[l].area();
  }
  g->max_row += 16;
}

Geometry MakeGeometry(int width, int height, BlendRect out, int bands) {
  Geometry g;
  g.levels = bands + 1;
  g.region = {{0, width}, {0, height}};
  g.q[0] = {{out.x, out.x + out.width}, {out.y, out.y + out.height}};
  for (int l = 1; l < g.levels; ++l) g.q[l] = Coarser(g.q[l - 1]);
  // Nodes a level can hold data at at all: those whose reductions reach the region. P is cut
  // to them, which changes nothing (the rest would be zero) but keeps a small region with
  // many bands (the coarse stage's) from carrying planes far larger than itself.
  Rect reach[kMaxBands + 1];
  reach[0] = g.region;
  for (int l = 1; l < g.levels; ++l) reach[l] = Coarser(reach[l - 1]);
  g.p[bands] = Intersect(g.q[bands], reach[bands]);
  for (int l = bands - 1; l >= 0; --l) {
    g.p[l] = Intersect(Hull(g.q[l], ReduceSource(g.p[l + 1])), reach[l]);
  }
  SizePlanes(&g);
  return g;
}

// Arena allocations start on 64-byte boundaries, so rows of planes stay vector aligned.
constexpr int64_t ArenaStep(int64_t floats) { return (floats + 15) & ~int64_t{15}; }

// Floats a session takes from the arena, as Session's constructor lays them out.
int64_t ArenaFloats(const Geometry& g) {
  int64_t n = 8 * ArenaStep(g.max_row);  // zero row and row buffers
  for (int l = 0; l < g.levels; ++l) {
    n += 5 * ArenaStep(g.layer_nodes[l]);             // one layer's N (r, g, b), a and w
    n += 4 * ArenaStep(g.q[l].area());                // accumulated numerator (r, g, b), weight sum
    if (l > 0) n += 3 * ArenaStep(g.gauss_nodes[l]);  // one layer's normalised Gaussian G
  }
  return n + ArenaStep(g.q[0].area());  // coverage
}

// ---- Row kernels. Plain loops over restrict pointers that compilers vectorise. ----

// t = (r0 + r4) + 4 (r1 + r3) + 6 r2: the vertical half of the 5-tap binomial (unscaled).
void VerticalReduce(const float* __restrict r0, const float* __restrict r1,
                    const float* __restrict r2, const float* __restrict r3,
                    const float* __restrict r4, float* __restrict t, int n) {
  for (int i = 0; i < n; ++i) t[i] = (r0[i] + r4[i]) + 4.0f * (r1[i] + r3[i]) + 6.0f * r2[i];
}

// out[n] = binomial of t around 2n, scaled by 1/256 (both halves' 1/16). `t` points at the
// fine node 2 * first_output - 2.
void HorizontalReduce(const float* __restrict t, float* __restrict out, int n) {
  constexpr float kScale = 1.0f / 256.0f;
  for (int i = 0; i < n; ++i) {
    const float* s = t + 2 * i;
    out[i] = ((s[0] + s[4]) + 4.0f * (s[1] + s[3]) + 6.0f * s[2]) * kScale;
  }
}

// EXPAND's vertical half for fine row parity: even rows take (1, 6, 1)/8 of coarse rows
// m-1, m, m+1; odd rows (1, 1)/2 of m, m+1.
void VerticalExpandEven(const float* __restrict a, const float* __restrict b,
                        const float* __restrict c, float* __restrict t, int n) {
  for (int i = 0; i < n; ++i) t[i] = (a[i] + c[i]) * 0.125f + b[i] * 0.75f;
}
void VerticalExpandOdd(const float* __restrict a, const float* __restrict b, float* __restrict t,
                       int n) {
  for (int i = 0; i < n; ++i) t[i] = (a[i] + b[i]) * 0.5f;
}

// EXPAND's horizontal half onto fine nodes [x0, x1): `t` holds coarse nodes from
// Coarser({x0, x1}).lo on. Even fine nodes 2m take (t[m-1] + t[m+1]) / 8 + 3/4 t[m], odd ones
// 2m+1 take (t[m] + t[m+1]) / 2.
void HorizontalExpand(const float* __restrict t, int t_lo, int x0, int x1, float* __restrict out) {
  int j = x0;
  float* o = out;
  if (j < x1 && (j & 1)) {
    const int m = FloorHalf(j) - t_lo;
    *o++ = (t[m] + t[m + 1]) * 0.5f;
    ++j;
  }
  const int pairs = (x1 - j) / 2;
  const float* s = t + (FloorHalf(j) - t_lo);
  for (int i = 0; i < pairs; ++i) {
    o[2 * i] = (s[i - 1] + s[i + 1]) * 0.125f + s[i] * 0.75f;
    o[2 * i + 1] = (s[i] + s[i + 1]) * 0.5f;
  }
  j += 2 * pairs;
  o += 2 * pairs;
  if (j < x1) {
    const int m = FloorHalf(j) - t_lo;
    *o = (t[m - 1] + t[m + 1]) * 0.125f + t[m] * 0.75f;
  }
}

}  // namespace

// ---- Scratch ----

struct BlendScratch::Arena {
  std::vector<float> floats;
};

BlendScratch::BlendScratch() : arena_(std::make_unique<Arena>()) {}
BlendScratch::~BlendScratch() = default;
BlendScratch::BlendScratch(BlendScratch&&) noexcept = default;
BlendScratch& BlendScratch::operator=(BlendScratch&&) noexcept = default;
int64_t BlendScratch::bytes() const {
  return arena_ ? static_cast<int64_t>(arena_->floats.capacity() * sizeof(float)) : 0;
}
void BlendScratch::Release() {
  if (arena_) std::vector<float>().swap(arena_->floats);
}

// ---- Options and sizing ----

Status MultiBandOptions::Check() const {
  if (bands < 0 || bands > kMaxBands) {
    return Status::Invalid("bands: " + std::to_string(bands) + " is outside 0.." +
                           std::to_string(kMaxBands));
  }
  return Status::Ok();
}

int BandsForOverlap(double overlap_px) {
  if (!(overlap_px >= 4.0)) return 1;  // also NaN
  // The coarsest band's weight is smoothed over about 4 x 2^bands pixels (a 5-tap kernel at
  // level `bands`), so 2^bands = overlap / 4 makes the widest transition about fill the
  // overlap; more bands only widen the halo (4 x 2^bands) every tile must read.
  const int b = static_cast<int>(std::floor(std::log2(overlap_px))) - 2;
  return std::clamp(b, 1, kMaxBands);
}

// The reductions reach 2 (2^l - 1) pixels down to level l and an EXPAND adds 2^(l+1) per level
// on the way back up; with the collapse's spans starting anywhere on the grid, the spans in
// MakeGeometry reach at most 4 * 2^bands - 4 pixels from a result pixel, and 4 * 2^bands is
// a multiple of 2^bands, which keeps a tile's halo-extended origin on the anchored grid.
int BlendHalo(int bands) { return bands <= 0 ? 0 : 4 << bands; }

// From an aligned rectangle the reductions' spans grow by 3 * 2^(bands - l) - 2 nodes below
// and 3 * 2^(bands - l) - 1 above at level l (MakeGeometry's recursions), so level 0 reaches
// at most 3 * 2^bands - 1 pixels out.
int BlendHaloAligned(int bands) { return bands <= 0 ? 0 : 3 << bands; }

MultiBandBlender::MultiBandBlender(const MultiBandOptions& options) : options_(options) {
  const Status s = options.Check();
  if (!s.ok()) throw StatusError(Status::Invalid("multi-band blender: " + s.message()));
}

int64_t MultiBandBlender::ScratchBytes(int width, int height, int out_width, int out_height,
                                       int bands, int max_layer_width, int max_layer_height) {
  // The most any placement of `out` inside the region needs: the reductions' spans unclipped
  // (as far from the region's edges as they reach), level 0 then clipped to the region's size.
  constexpr int kFar = 1 << 20;
  Geometry g = MakeGeometry(2 * kFar, 2 * kFar, BlendRect{kFar, kFar, out_width, out_height},
                            std::clamp(bands, 0, kMaxBands));
  Rect reach{{0, width}, {0, height}};
  for (int l = 0; l < g.levels; ++l) {
    if (l > 0) reach = Coarser(reach);
    g.p[l].x.hi = g.p[l].x.lo + std::min(g.p[l].x.size(), reach.x.size());
    g.p[l].y.hi = g.p[l].y.lo + std::min(g.p[l].y.size(), reach.y.size());
  }
  SizePlanes(&g);
  if (max_layer_width > 0) BoundLayers(&g, max_layer_width, max_layer_height);
  return ArenaFloats(g) * static_cast<int64_t>(sizeof(float));
}

// ---- Session ----

struct MultiBandBlender::Session::State {
  int bands = 0;
  int width = 0;
  int height = 0;
  int64_t origin_x = 0, origin_y = 0;
  const CoarseTop* top = nullptr;
  Geometry geo;
  float* zero_row = nullptr;
  float* rows[7] = {};            // row buffers, max_row floats each
  Plane layer[kMaxBands + 1][5];  // one layer's N r, g, b, a, w over p[l]
  Plane gauss[kMaxBands + 1][3];  // one layer's G over q[l] (l >= 1; level 0 uses N)
  Plane acc[kMaxBands + 1][4];    // numerator r, g, b and weight sum over q[l]
  Plane coverage;                 // over q[0]
  bool finished = false;

  void Reduce(int l, const Rect& src_active, const Rect& dst_active);
  void BoxTop(const Rect& box);
  void CopyTop(const BlendLayer& in);
  void Normalise(int l, const Rect& active);
  void Accumulate(int l, const Rect& weight_active, const Rect& next_active);
  void SmoothedWeightRow(const Rect& box, int y, Span cols, float* out) const;
  bool FillLevel0(const BlendLayer& in, Rect* box, Rect* wbox);
  const float* alone = nullptr;  // AddAlone's colour, added back in Finish
  int64_t alone_stride = 0;      // its pixels per row
  bool smooth_finest = false;
  Rect box0;  // the current layer's valid box at level 0
  // Layers' valid pixels fit in max_w x max_h (0: unbounded): the per-layer planes are then
  // anchored to each layer's active boxes (Plane::Anchor) rather than held over the region.
  int max_w = 0, max_h = 0;
  void Expand(const Plane& coarse, const Rect& coarse_valid, int i, Span fine, float* out) const;
};

MultiBandBlender::Session::Session(const MultiBandBlender& blender, int64_t origin_x,
                                   int64_t origin_y, int width, int height, BlendRect out,
                                   BlendScratch* scratch, const CoarseTop* top,
                                   int max_layer_width, int max_layer_height)
    : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.bands = blender.options().bands;
  s.width = width;
  s.height = height;
  s.origin_x = origin_x;
  s.origin_y = origin_y;
  s.top = top;
  // With no bands the blend is a cut along the seams, as asked.
  s.smooth_finest = blender.options().smooth_finest && s.bands > 0;
  SOFFIT_CHECK(top == nullptr || (s.bands >= 1 && top->rgb != nullptr),
               "a two-stage blend needs at least one band below its coarse level");
  const int64_t grid = int64_t{1} << s.bands;
  SOFFIT_CHECK(origin_x % grid == 0 && origin_y % grid == 0,
               "blend region origin (" << origin_x << ", " << origin_y
                                       << ") is not a multiple of 2^bands = " << grid);
  SOFFIT_CHECK(width > 0 && height > 0, "blend region " << width << " x " << height);
  SOFFIT_CHECK(out.x >= 0 && out.y >= 0 && out.width > 0 && out.height > 0 &&
                   out.x + out.width <= width && out.y + out.height <= height,
               "blend output rectangle " << out.x << "," << out.y << " " << out.width << "x"
                                         << out.height << " is not inside the region");
  SOFFIT_CHECK(scratch != nullptr && scratch->arena_ != nullptr, "blend session needs scratch");
  SOFFIT_CHECK(max_layer_width >= 0 && max_layer_height >= 0 &&
                   (max_layer_width > 0) == (max_layer_height > 0),
               "blend session layer bound " << max_layer_width << " x " << max_layer_height);
  SOFFIT_CHECK(max_layer_width == 0 || top == nullptr,
               "a two-stage blend session takes no layer bound");
  s.geo = MakeGeometry(width, height, out, s.bands);
  s.max_w = max_layer_width;
  s.max_h = max_layer_height;
  if (s.max_w > 0) BoundLayers(&s.geo, s.max_w, s.max_h);
  const Geometry& g = s.geo;

  std::vector<float>& arena = scratch->arena_->floats;
  const int64_t need = ArenaFloats(g);
  if (static_cast<int64_t>(arena.size()) < need) {
    arena.clear();
    arena.shrink_to_fit();
    arena.resize(static_cast<size_t>(need));
  }
  float* cursor = arena.data();
  const auto take = [&](int64_t n) {
    float* p = cursor;
    cursor += ArenaStep(n);
    SOFFIT_CHECK(cursor <= arena.data() + arena.size(), "blend arena overrun");
    return p;
  };
  const auto plane = [&](const Rect& r, int64_t nodes) {
    Plane p;
    p.store = r;
    p.stride = r.x.size();
    p.capacity = nodes;
    p.data = take(nodes);
    return p;
  };
  s.zero_row = take(g.max_row);
  std::fill_n(s.zero_row, g.max_row, 0.0f);
  for (float*& r : s.rows) r = take(g.max_row);
  // Bounded, the per-layer planes get their stores with each layer (Add).
  for (int l = 0; l < g.levels; ++l) {
    for (Plane& p : s.layer[l]) p = plane(s.max_w > 0 ? Rect{} : g.p[l], g.layer_nodes[l]);
    for (Plane& p : s.acc[l]) {
      p = plane(g.q[l], g.q[l].area());
      std::fill_n(p.data, g.q[l].area(), 0.0f);
    }
    if (l > 0) {
      for (Plane& p : s.gauss[l]) p = plane(s.max_w > 0 ? Rect{} : g.q[l], g.gauss_nodes[l]);
    }
  }
  s.coverage = plane(g.q[0], g.q[0].area());
  std::fill_n(s.coverage.data, g.q[0].area(), 0.0f);
}

MultiBandBlender::Session::~Session() = default;

// Level l (active nodes `src`) to level l + 1 (active nodes `dst`), all five planes. Rows and
// columns outside `src` read as zero (invalid), through the zero row and zeroed row ends.
void MultiBandBlender::Session::State::Reduce(int l, const Rect& src, const Rect& dst) {
  const Span sx = ReduceSource(dst.x);  // fine columns the horizontal pass reads
  Span inside = Intersect(sx, src.x);
  if (inside.empty()) inside = {sx.lo, sx.lo};
  float* t = rows[0];
  for (int c = 0; c < 5; ++c) {
    const Plane& in = layer[l][c];
    const Plane& out = layer[l + 1][c];
    // Zero the row ends outside the source once per plane; the vertical pass never writes
    // them.
    std::fill(t, t + (inside.lo - sx.lo), 0.0f);
    std::fill(t + (inside.hi - sx.lo), t + sx.size(), 0.0f);
    for (int m = dst.y.lo; m < dst.y.hi; ++m) {
      const float* r[5];
      for (int k = 0; k < 5; ++k) {
        const int y = 2 * m - 2 + k;
        r[k] = (y >= src.y.lo && y < src.y.hi && !inside.empty()) ? in.at(inside.lo, y) : zero_row;
      }
      VerticalReduce(r[0], r[1], r[2], r[3], r[4], t + (inside.lo - sx.lo), inside.size());
      HorizontalReduce(t, out.at(dst.x.lo, m), dst.x.size());
    }
  }
}

// A two-stage blend's top level: G_top over q[top] as the box means of the valid level-0
// pixels (`box`: where they can be non-zero). The sums are exact in double (at most 2^20
// floats of 24 bits), so the order of summation cannot matter and the coarse stage, which
// sums the same pixels, gets the same bits.
void MultiBandBlender::Session::State::BoxTop(const Rect& box) {
  const int L = bands;
  const Rect& q = geo.q[L];
  for (int ny = q.y.lo; ny < q.y.hi; ++ny) {
    const int y0 = std::max<int>(static_cast<int>(BoxMeanFirstPixel(ny, L)), box.y.lo);
    const int y1 = std::min<int>(static_cast<int>(BoxMeanFirstPixel(ny + 1, L)), box.y.hi);
    for (int nx = q.x.lo; nx < q.x.hi; ++nx) {
      const int x0 = std::max<int>(static_cast<int>(BoxMeanFirstPixel(nx, L)), box.x.lo);
      const int x1 = std::min<int>(static_cast<int>(BoxMeanFirstPixel(nx + 1, L)), box.x.hi);
      double sum[4] = {0, 0, 0, 0};
      for (int y = y0; y < y1; ++y) {
        for (int c = 0; c < 4; ++c) {
          const float* __restrict row = layer[0][c].at(0, y);
          double t = 0;
          for (int x = x0; x < x1; ++x) t += row[x];
          sum[c] += t;
        }
      }
      for (int c = 0; c < 3; ++c) {
        *gauss[L][c].at(nx, ny) = sum[3] > 0 ? static_cast<float>(sum[c] / sum[3]) : 0.0f;
      }
    }
  }
}

// BoxTop's result from the caller's means (BlendLayer::means): the same values, read.
void MultiBandBlender::Session::State::CopyTop(const BlendLayer& in) {
  const int L = bands;
  const Rect& q = geo.q[L];
  const int64_t gx0 = (origin_x >> L) - in.means_x, gy0 = (origin_y >> L) - in.means_y;
  for (int ny = q.y.lo; ny < q.y.hi; ++ny) {
    const int64_t my = gy0 + ny;
    const bool row_in = my >= 0 && my < in.means_h;
    for (int c = 0; c < 3; ++c) {
      float* __restrict out = gauss[L][c].at(q.x.lo, ny);
      for (int nx = q.x.lo; nx < q.x.hi; ++nx) {
        const int64_t mx = gx0 + nx;
        out[nx - q.x.lo] = row_in && mx >= 0 && mx < in.means_w
                               ? in.means[static_cast<size_t>((my * in.means_w + mx) * 3 + c)]
                               : 0.0f;
      }
    }
  }
}

// G = N / a for level l >= 1 over the active part of q[l].
void MultiBandBlender::Session::State::Normalise(int l, const Rect& active) {
  const Rect r = Intersect(active, geo.q[l]);
  for (int y = r.y.lo; y < r.y.hi; ++y) {
    const float* __restrict a = layer[l][3].at(r.x.lo, y);
    for (int c = 0; c < 3; ++c) {
      const float* __restrict n = layer[l][c].at(r.x.lo, y);
      float* __restrict out = gauss[l][c].at(r.x.lo, y);
      for (int x = 0; x < r.x.size(); ++x) out[x] = n[x] / std::max(a[x], kTiny);
    }
  }
}

// EXPAND of `coarse` (valid over `valid`, zero elsewhere) onto fine row i, columns `fine`.
void MultiBandBlender::Session::State::Expand(const Plane& coarse, const Rect& valid, int i,
                                              Span fine, float* out) const {
  const Span cx = Coarser(fine);
  Span in = Intersect(cx, valid.x);
  if (in.empty()) in = {cx.lo, cx.lo};
  float* t = rows[1];
  std::fill(t, t + (in.lo - cx.lo), 0.0f);
  std::fill(t + (in.hi - cx.lo), t + cx.size(), 0.0f);
  const auto row = [&](int m) {
    return (m >= valid.y.lo && m < valid.y.hi && !in.empty()) ? coarse.at(in.lo, m) : zero_row;
  };
  if (!in.empty()) {
    if ((i & 1) == 0) {
      const int m = FloorHalf(i);
      VerticalExpandEven(row(m - 1), row(m), row(m + 1), t + (in.lo - cx.lo), in.size());
    } else {
      const int m = FloorHalf(i);
      VerticalExpandOdd(row(m), row(m + 1), t + (in.lo - cx.lo), in.size());
    }
  }
  HorizontalExpand(t, cx.lo, fine.lo, fine.hi, out);
}

// Row y of the level-0 weight smoothed by the binomial over columns `cols`, times validity;
// the weight plane holds data inside `box` only and reads as 0 elsewhere.
void MultiBandBlender::Session::State::SmoothedWeightRow(const Rect& box, int y, Span cols,
                                                         float* out) const {
  const Plane& w = layer[0][4];
  float* __restrict t = rows[4];  // vertical pass over cols.lo - 2 .. cols.hi + 2
  const int lo = cols.lo - 2, hi = cols.hi + 2;
  std::fill(t, t + (hi - lo), 0.0f);
  const Span in = Intersect({lo, hi}, box.x);
  static constexpr float kTap[5] = {1 / 16.0f, 4 / 16.0f, 6 / 16.0f, 4 / 16.0f, 1 / 16.0f};
  for (int k = 0; k < 5; ++k) {
    const int yy = y + k - 2;
    if (yy < box.y.lo || yy >= box.y.hi || in.empty()) continue;
    const float* __restrict r = w.at(in.lo, yy);
    float* __restrict o = t + (in.lo - lo);
    for (int x = 0; x < in.size(); ++x) o[x] += kTap[k] * r[x];
  }
  const float* __restrict a = layer[0][3].at(cols.lo, y);
  for (int x = 0; x < cols.size(); ++x) {
    const float* s = t + x;
    out[x] = ((s[0] + s[4]) * kTap[0] + (s[1] + s[3]) * kTap[1] + s[2] * kTap[2]) * a[x];
  }
}

// Adds one layer's band l: num += (G_l - EXPAND(G_{l+1})) w_l, den += w_l, over the part of
// q[l] where its weight pyramid can be non-zero; at the coarsest level the band is G itself.
void MultiBandBlender::Session::State::Accumulate(int l, const Rect& weight_active,
                                                  const Rect& next_active) {
  // Smoothed, the finest weight reaches 2 pixels past the weighted box, within the valid one.
  const bool smooth = l == 0 && smooth_finest;
  const Rect reach = smooth ? Intersect(Rect{{weight_active.x.lo - 2, weight_active.x.hi + 2},
                                             {weight_active.y.lo - 2, weight_active.y.hi + 2}},
                                        box0)
                            : weight_active;
  const Rect r = Intersect(reach, geo.q[l]);
  if (r.empty()) return;
  const bool top = l == bands;
  const Plane* g = l == 0 ? layer[0] : gauss[l];
  const Rect next_valid = top ? Rect{} : Intersect(next_active, geo.q[l + 1]);
  const int n = r.x.size();
  for (int y = r.y.lo; y < r.y.hi; ++y) {
    const float* __restrict w = layer[l][4].at(r.x.lo, y);
    if (smooth) {
      SmoothedWeightRow(box0, y, r.x, rows[3]);
      w = rows[3];
    } else if (l > 0) {
      // The band's weight is the seam weight's Gaussian times the layer's own validity
      // there: where a coarse weight has spread past the layer's footprint, its extrapolated
      // content yields to the layers that have data (level 0: validity is already in w).
      const float* __restrict a = layer[l][3].at(r.x.lo, y);
      float* __restrict wa = rows[3];
      for (int x = 0; x < n; ++x) wa[x] = w[x] * a[x];
      w = wa;
    }
    float* __restrict den = acc[l][3].at(r.x.lo, y);
    for (int x = 0; x < n; ++x) den[x] += w[x];
    for (int c = 0; c < 3; ++c) {
      const float* __restrict gc = g[c].at(r.x.lo, y);
      float* __restrict num = acc[l][c].at(r.x.lo, y);
      if (top) {
        for (int x = 0; x < n; ++x) num[x] += gc[x] * w[x];
      } else {
        float* __restrict e = rows[2];
        Expand(gauss[l + 1][c], next_valid, y, r.x, e);
        for (int x = 0; x < n; ++x) num[x] += (gc[x] - e[x]) * w[x];
      }
    }
  }
}

// Coverage over the output, then the layer's level-0 planes (premultiplied colour, validity,
// weight where valid) over its valid box; `box_out` and `wbox_out` get the valid and the
// weighted boxes. False when the layer has no data or no weight near the output.
bool MultiBandBlender::Session::State::FillLevel0(const BlendLayer& in, Rect* box_out,
                                                  Rect* wbox_out) {
  const Geometry& g = geo;
  // The pixels the arrays cover (BlendLayer::rect_*), and offsets into them.
  const Rect arrays =
      in.rect_w > 0 ? Rect{{in.rect_x, in.rect_x + in.rect_w}, {in.rect_y, in.rect_y + in.rect_h}}
                    : g.region;
  const int64_t W = in.stride > 0 ? in.stride : arrays.x.size();
  const auto at = [&](int x, int y) {
    return int64_t{y - arrays.y.lo} * W + (x - arrays.x.lo);
  };
  // Coverage over the output, whatever the weight.
  const Rect q0 = Intersect(g.q[0], arrays);
  for (int y = q0.y.lo; y < q0.y.hi; ++y) {
    const uint8_t* __restrict v = in.valid + at(q0.x.lo, y);
    float* __restrict cov = coverage.at(q0.x.lo, y);
    for (int x = 0; x < q0.x.size(); ++x) cov[x] = v[x] ? 1.0f : cov[x];
  }

  // The layer's valid bounding box inside p[0]: nothing outside it is ever computed.
  const Rect p0 = Intersect(g.p[0], arrays);
  Rect box{{p0.x.hi, p0.x.lo}, {p0.y.hi, p0.y.lo}};
  for (int y = p0.y.lo; y < p0.y.hi; ++y) {
    const uint8_t* v = in.valid + at(p0.x.lo, y);
    const int n = p0.x.size();
    // Rows without data are common (a layer meeting part of the region): one vectorised
    // pass rejects them before the scans.
    uint8_t any = 0;
    for (int x = 0; x < n; ++x) any |= v[x];
    if (any == 0) continue;
    int x0 = 0;
    while (!v[x0]) ++x0;
    int x1 = n;
    while (!v[x1 - 1]) --x1;
    box.x.lo = std::min(box.x.lo, p0.x.lo + x0);
    box.x.hi = std::max(box.x.hi, p0.x.lo + x1);
    box.y.lo = std::min(box.y.lo, y);
    box.y.hi = y + 1;
  }
  if (box.x.lo >= box.x.hi || box.y.lo >= box.y.hi) return false;  // no data near the output
  if (max_w > 0) {
    SOFFIT_CHECK(box.x.size() <= max_w && box.y.size() <= max_h,
                 "blend layer's valid box " << box.x.size() << " x " << box.y.size()
                                            << " is larger than the session's bound " << max_w
                                            << " x " << max_h);
    for (Plane& p : layer[0]) p.Anchor(box);
  }

  // Level 0 planes: premultiplied colour, validity, and the weight where valid.
  Rect wbox{{box.x.hi, box.x.lo}, {box.y.hi, box.y.lo}};
  for (int y = box.y.lo; y < box.y.hi; ++y) {
    const float* __restrict rgb = in.rgb + at(box.x.lo, y) * 3;
    const uint8_t* __restrict v = in.valid + at(box.x.lo, y);
    float* __restrict nr = layer[0][0].at(box.x.lo, y);
    float* __restrict ng = layer[0][1].at(box.x.lo, y);
    float* __restrict nb = layer[0][2].at(box.x.lo, y);
    float* __restrict a = layer[0][3].at(box.x.lo, y);
    float* __restrict w = layer[0][4].at(box.x.lo, y);
    const int n = box.x.size();
    for (int x = 0; x < n; ++x) {
      // Selects, not products: invalid colour may be anything, NaN included.
      const bool ok = v[x] != 0;
      nr[x] = ok ? rgb[3 * x] : 0.0f;
      ng[x] = ok ? rgb[3 * x + 1] : 0.0f;
      nb[x] = ok ? rgb[3 * x + 2] : 0.0f;
      a[x] = ok ? 1.0f : 0.0f;
    }
    if (in.weight != nullptr) {
      const float* __restrict wt = in.weight + at(box.x.lo, y);
      for (int x = 0; x < n; ++x) w[x] = v[x] != 0 ? wt[x] : 0.0f;
    } else {
      const int32_t* __restrict own = in.owner + at(box.x.lo, y);
      const int32_t id = in.owner_id;
      for (int x = 0; x < n; ++x) w[x] = v[x] != 0 && own[x] == id ? 1.0f : 0.0f;
    }
    int x0 = 0;
    while (x0 < n && !(w[x0] > 0.0f)) ++x0;
    if (x0 == n) continue;
    int x1 = n;
    while (!(w[x1 - 1] > 0.0f)) --x1;
    wbox.x.lo = std::min(wbox.x.lo, box.x.lo + x0);
    wbox.x.hi = std::max(wbox.x.hi, box.x.lo + x1);
    wbox.y.lo = std::min(wbox.y.lo, y);
    wbox.y.hi = y + 1;
  }
  *box_out = box;
  *wbox_out = wbox;
  // No weight: no contribution.
  return wbox.x.lo < wbox.x.hi && wbox.y.lo < wbox.y.hi;
}

void MultiBandBlender::Session::Add(const BlendLayer& in) {
  State& s = *state_;
  SOFFIT_CHECK(!s.finished, "blend session: Add after Finish");
  SOFFIT_CHECK(in.complete(), "blend layer with a null array");
  const Geometry& g = s.geo;
  SOFFIT_CHECK(in.rect_w == 0 || (in.rect_x >= 0 && in.rect_y >= 0 && in.rect_w > 0 &&
                                  in.rect_h > 0 && in.rect_x + in.rect_w <= s.width &&
                                  in.rect_y + in.rect_h <= s.height),
               "blend layer arrays " << in.rect_x << "," << in.rect_y << " " << in.rect_w << "x"
                                     << in.rect_h << " are not inside the region");

  Rect box, wbox;
  if (!s.FillLevel0(in, &box, &wbox)) return;
  s.box0 = box;
  // Active rectangles per level: where validity (and weight) can be non-zero.
  Rect active[kMaxBands + 1];
  Rect weighted[kMaxBands + 1];
  active[0] = box;
  weighted[0] = wbox;
  for (int l = 1; l < g.levels; ++l) {
    active[l] = Intersect(Coarser(active[l - 1]), g.p[l]);
    weighted[l] = Intersect(Coarser(weighted[l - 1]), active[l]);
    // Bounded: this layer's planes over its own boxes, all that is ever read or written of
    // them (Reduce, Normalise and Accumulate stay inside the active boxes).
    if (s.max_w > 0) {
      for (Plane& p : s.layer[l]) p.Anchor(active[l]);
      for (Plane& p : s.gauss[l]) p.Anchor(Intersect(active[l], g.q[l]));
    }
  }
  for (int l = 0; l + 1 < g.levels; ++l) {
    if (!active[l + 1].empty()) s.Reduce(l, active[l], active[l + 1]);
  }
  for (int l = 1; l < g.levels; ++l) s.Normalise(l, active[l]);
  // Two-stage: the top level is the box means, and its blend is the coarse stage's.
  if (s.top != nullptr) {
    if (in.means != nullptr) {
      s.CopyTop(in);
    } else {
      s.BoxTop(box);
    }
  }
  const int accumulated = s.top != nullptr ? g.levels - 1 : g.levels;
  for (int l = 0; l < accumulated; ++l) {
    s.Accumulate(l, weighted[l], l + 1 < g.levels ? active[l + 1] : Rect{});
  }
}

void MultiBandBlender::Session::AddAlone(const BlendLayer& in) {
  State& s = *state_;
  SOFFIT_CHECK(!s.finished && s.top != nullptr && s.alone == nullptr,
               "blend session: AddAlone needs a fresh two-stage session");
  SOFFIT_CHECK(in.complete(), "blend layer with a null array");
  SOFFIT_CHECK(in.rect_w == 0, "blend session: AddAlone takes arrays over the whole region");
  Rect box, wbox;
  s.FillLevel0(in, &box, &wbox);
  s.alone = in.rgb;
  s.alone_stride = in.stride > 0 ? in.stride : s.width;
  if (box.x.lo >= box.x.hi || box.y.lo >= box.y.hi) return;  // no data: Finish gives 0
  if (in.means != nullptr) {
    s.CopyTop(in);
  } else {
    s.BoxTop(box);
  }
}

void MultiBandBlender::Session::Finish(float* out_rgb, float* out_alpha, int64_t rgb_stride,
                                       int64_t alpha_stride) {
  State& s = *state_;
  SOFFIT_CHECK(!s.finished, "blend session: Finish twice");
  s.finished = true;
  const Geometry& g = s.geo;
  const int top = s.bands;
  // R_top = num / den; then R_l = num_l / den_l + EXPAND(R_{l+1}), in place in the numerators.
  for (int l = top; l >= 0; --l) {
    const Rect& q = g.q[l];
    const int n = q.x.size();
    for (int y = q.y.lo; y < q.y.hi; ++y) {
      const float* __restrict den = s.acc[l][3].at(q.x.lo, y);
      for (int c = 0; c < 3; ++c) {
        float* __restrict num = s.acc[l][c].at(q.x.lo, y);
        if (l == top && s.top != nullptr) {
          // The coarse stage's result at this level, by absolute node.
          const int64_t gy = (s.origin_y >> top) + y;
          const int64_t gx0 = (s.origin_x >> top) + q.x.lo;
          for (int x = 0; x < n; ++x) {
            const int64_t gx = gx0 + x;
            const bool inside = gx >= 0 && gy >= 0 && gx < s.top->nodes_x && gy < s.top->nodes_y;
            num[x] = inside ? s.top->rgb[(gy * s.top->nodes_x + gx) * 3 + c] : 0.0f;
          }
          // Alone, the bands below telescope to the layer itself: what is collapsed is the
          // coarse stage's correction to its box means, added back to its pixels below.
          if (s.alone != nullptr) {
            const float* __restrict gm = s.gauss[l][c].at(q.x.lo, y);
            for (int x = 0; x < n; ++x) num[x] -= gm[x];
          }
        } else if (l == top) {
          for (int x = 0; x < n; ++x) num[x] = num[x] / std::max(den[x], kTiny);
        } else {
          float* __restrict e = s.rows[2];
          s.Expand(s.acc[l + 1][c], g.q[l + 1], y, q.x, e);
          for (int x = 0; x < n; ++x) num[x] = num[x] / std::max(den[x], kTiny) + e[x];
        }
      }
    }
  }
  const Rect& q0 = g.q[0];
  const int w = q0.x.size();
  if (rgb_stride == 0) rgb_stride = int64_t{w} * 3;
  if (alpha_stride == 0) alpha_stride = w;
  for (int y = q0.y.lo; y < q0.y.hi; ++y) {
    const float* __restrict cov = s.coverage.at(q0.x.lo, y);
    const float* __restrict r = s.acc[0][0].at(q0.x.lo, y);
    const float* __restrict gr = s.acc[0][1].at(q0.x.lo, y);
    const float* __restrict b = s.acc[0][2].at(q0.x.lo, y);
    float* __restrict o = out_rgb + (y - q0.y.lo) * rgb_stride;
    if (s.alone != nullptr) {
      const float* __restrict in = s.alone + (int64_t{y} * s.alone_stride + q0.x.lo) * 3;
      for (int x = 0; x < w; ++x) {
        // Selects: the layer's colour where it is invalid may be anything.
        const bool ok = cov[x] > 0;
        o[3 * x] = ok ? r[x] + in[3 * x] : 0.0f;
        o[3 * x + 1] = ok ? gr[x] + in[3 * x + 1] : 0.0f;
        o[3 * x + 2] = ok ? b[x] + in[3 * x + 2] : 0.0f;
      }
    } else {
      for (int x = 0; x < w; ++x) {
        o[3 * x] = r[x] * cov[x];
        o[3 * x + 1] = gr[x] * cov[x];
        o[3 * x + 2] = b[x] * cov[x];
      }
    }
    if (out_alpha != nullptr) {
      std::memcpy(out_alpha + (y - q0.y.lo) * alpha_stride, cov, sizeof(float) * w);
    }
  }
}

// ---- TopExpansion ----

struct TopExpansion::State {
  int level = 0;
  Rect q[kMaxBands + 1];  // absolute node spans per level, q[0] the output pixels
  std::vector<float> planes[kMaxBands + 1][3];
  std::vector<float> row;  // EXPAND's vertical pass
};

TopExpansion::TopExpansion() : state_(std::make_unique<State>()) {}
TopExpansion::~TopExpansion() = default;

void TopExpansion::Prepare(int level, int64_t x, int64_t y, int width, int height) {
  State& s = *state_;
  SOFFIT_CHECK(level >= 1 && level <= kMaxBands, "top expansion level " << level);
  SOFFIT_CHECK(width > 0 && height > 0 && x > -(int64_t{1} << 30) && y > -(int64_t{1} << 30) &&
                   x + width < (int64_t{1} << 30) && y + height < (int64_t{1} << 30),
               "top expansion rectangle " << x << "," << y << " " << width << "x" << height);
  s.level = level;
  s.q[0] = {{static_cast<int>(x), static_cast<int>(x) + width},
            {static_cast<int>(y), static_cast<int>(y) + height}};
  size_t widest = 0;
  for (int l = 1; l <= level; ++l) s.q[l] = Coarser(s.q[l - 1]);
  for (int l = 0; l <= level; ++l) {
    for (auto& p : s.planes[l]) p.resize(static_cast<size_t>(s.q[l].area()));
    widest = std::max(widest, static_cast<size_t>(s.q[l].x.size()));
  }
  s.row.resize(widest + 16);
}

int64_t TopExpansion::top_x0() const { return state_->q[state_->level].x.lo; }
int64_t TopExpansion::top_y0() const { return state_->q[state_->level].y.lo; }
int TopExpansion::top_width() const { return state_->q[state_->level].x.size(); }
int TopExpansion::top_height() const { return state_->q[state_->level].y.size(); }
float* TopExpansion::top(int c) { return state_->planes[state_->level][c].data(); }

void TopExpansion::Run() {
  State& s = *state_;
  // R_l = EXPAND(R_{l+1}) over q[l], as Session::Finish collapses after AddAlone (there the
  // bands below the top add exactly 0): q[l + 1] = Coarser(q[l]) holds every node EXPAND
  // reads, so no row or column needs the zero padding a session's planes do.
  for (int l = s.level - 1; l >= 0; --l) {
    const Rect& fine = s.q[l];
    const Rect& coarse = s.q[l + 1];
    const int cw = coarse.x.size();
    for (int c = 0; c < 3; ++c) {
      const float* src = s.planes[l + 1][c].data();
      float* dst = s.planes[l][c].data();
      const auto crow = [&](int m) { return src + int64_t{m - coarse.y.lo} * cw; };
      for (int i = fine.y.lo; i < fine.y.hi; ++i) {
        const int m = FloorHalf(i);
        if ((i & 1) == 0) {
          VerticalExpandEven(crow(m - 1), crow(m), crow(m + 1), s.row.data(), cw);
        } else {
          VerticalExpandOdd(crow(m), crow(m + 1), s.row.data(), cw);
        }
        HorizontalExpand(s.row.data(), coarse.x.lo, fine.x.lo, fine.x.hi,
                         dst + int64_t{i - fine.y.lo} * fine.x.size());
      }
    }
  }
}

const float* TopExpansion::row(int c, int y) const {
  return state_->planes[0][c].data() + int64_t{y} * state_->q[0].x.size();
}

// ---- The one-call form ----

void MultiBandBlender::Blend(int64_t origin_x, int64_t origin_y, int width, int height,
                             const std::vector<BlendLayer>& layers, float* out_rgb,
                             float* out_alpha) const {
  BlendScratch scratch;
  Session session(*this, origin_x, origin_y, width, height, BlendRect{0, 0, width, height},
                  &scratch);
  for (const BlendLayer& layer : layers) session.Add(layer);
  session.Finish(out_rgb, out_alpha);
}

}  // namespace soffit
