#include "engine/render/seam_owner.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/check.h"

namespace soffit {
namespace {

inline double SquaredDistanceToSegment(double px, double py, const SeamOwner::Edge& e) {
  const double ex = e.b.x() - e.a.x(), ey = e.b.y() - e.a.y();
  const double qx = px - e.a.x(), qy = py - e.a.y();
  const double len2 = ex * ex + ey * ey;
  double t = len2 > 0 ? (qx * ex + qy * ey) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  const double dx = qx - t * ex, dy = qy - t * ey;
  return dx * dx + dy * dy;
}

// d[i] = min(d[i], squared distance from (px0 + i, py) to e) for i < n: SquaredDistanceToSegment
// with the edge's constants hoisted and no branch in the loop, so it vectorises; the values
// are the same to the bit.
inline void RowSquaredDistanceToSegment(double px0, double py, int64_t n, const SeamOwner::Edge& e,
                                        double* __restrict d) {
  const double ex = e.b.x() - e.a.x(), ey = e.b.y() - e.a.y();
  const double qy = py - e.a.y();
  const double len2 = ex * ex + ey * ey;
  // len2 == 0 gives t = 0 for every pixel, as SquaredDistanceToSegment's test does.
  const double num_scale = len2 > 0 ? 1.0 : 0.0;
  const double den = len2 > 0 ? len2 : 1.0;
  for (int64_t i = 0; i < n; ++i) {
    const double qx = (px0 + static_cast<double>(i)) - e.a.x();
    double t = (qx * ex + qy * ey) * num_scale / den;
    t = std::min(std::max(t, 0.0), 1.0);
    const double dx = qx - t * ex, dy = qy - t * ey;
    d[i] = std::min(d[i], dx * dx + dy * dy);
  }
}

// Squared distance from a point to the closed box [x0, x1] x [y0, y1].
inline double SquaredDistanceToBox(const Eigen::Vector2d& p, double x0, double y0, double x1,
                                   double y1) {
  const double dx = std::max({x0 - p.x(), 0.0, p.x() - x1});
  const double dy = std::max({y0 - p.y(), 0.0, p.y() - y1});
  return dx * dx + dy * dy;
}

// A lower bound of the squared distance from the segment to any point of the box: 0 if they
// meet, else the closest of endpoints-to-box and box-corners-to-segment (for disjoint convex
// sets the nearest pair has a vertex of one of them).
double SquaredDistanceBoxToSegment(const SeamOwner::Edge& e, double x0, double y0, double x1,
                                   double y1) {
  if (FootprintIndex::PolygonMeetsRect({e.a, e.b}, x0, y0, x1, y1)) return 0;
  double d = std::min(SquaredDistanceToBox(e.a, x0, y0, x1, y1),
                      SquaredDistanceToBox(e.b, x0, y0, x1, y1));
  for (double x : {x0, x1}) {
    for (double y : {y0, y1}) d = std::min(d, SquaredDistanceToSegment(x, y, e));
  }
  return d;
}

}  // namespace

double SeamOwner::BorderDistance(int image, double x, double y) const {
  const Footprint* fp = index_->footprint(image);
  SOFFIT_CHECK(fp != nullptr, "image " << image << " has no footprint");
  double best = std::numeric_limits<double>::max();
  const auto& poly = fp->polygon;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    best = std::min(best, SquaredDistanceToSegment(x, y, Edge{poly[j], poly[i]}));
  }
  return std::sqrt(best);
}

void SeamOwner::Assign(const PixelRect& rect, const std::vector<int>& images,
                       const std::vector<const uint8_t*>& valid, Scratch* scratch,
                       int32_t* owner) const {
  SOFFIT_CHECK(images.size() == valid.size(), "one validity mask per layer");
  const size_t layers = images.size();
  const int64_t n = rect.pixel_count();
  std::fill(owner, owner + n, -1);
  if (layers == 0) return;

  // Blocks of kBlock x kBlock pixels, each with its own edge selection: the smaller the
  // block, the fewer edges can be nearest in it (a pixel's result is the same either way).
  constexpr int64_t kBlock = 32;
  scratch->edges.resize(layers);
  for (int64_t by = 0; by < rect.height; by += kBlock) {
    for (int64_t bx = 0; bx < rect.width; bx += kBlock) {
      const int64_t bw = std::min(kBlock, rect.width - bx), bh = std::min(kBlock, rect.height - by);
      AssignBlock(rect, {rect.x + bx, rect.y + by, bw, bh}, images, valid, scratch, owner);
    }
  }
}

void SeamOwner::AssignBlock(const PixelRect& rect, const PixelRect& block,
                            const std::vector<int>& images,
                            const std::vector<const uint8_t*>& valid, Scratch* scratch,
                            int32_t* owner) const {
  const size_t layers = images.size();
  // Which layers are valid in the block, and whether any pixel is contested at all.
  std::vector<char>& present = scratch->present;
  present.assign(layers, 0);
  bool contested = false;
  for (int64_t j = 0; j < block.height; ++j) {
    const int64_t row = (block.y - rect.y + j) * rect.width + (block.x - rect.x);
    for (int64_t i = 0; i < block.width; ++i) {
      const size_t k = static_cast<size_t>(row + i);
      int first = -1, count = 0;
      for (size_t l = 0; l < layers; ++l) {
        if (valid[l][k] != 0) {
          if (first < 0) first = static_cast<int>(l);
          ++count;
          present[l] = 1;
        }
      }
      owner[k] = first;
      contested |= count > 1;
    }
  }
  if (!contested) return;

  // Keep, per present layer, the edges that can be nearest somewhere in the block, and
  // bound the layer's border distance over the block: every pixel's is at most `upper`
  // (its nearest edge is no farther than the edge whose farthest corner is nearest) and at
  // least `lower` (the nearest any kept edge comes to the box).
  const double x0 = static_cast<double>(block.x), y0 = static_cast<double>(block.y);
  const double x1 = static_cast<double>(block.x_end() - 1),
               y1 = static_cast<double>(block.y_end() - 1);
  std::vector<double>& lower_bound = scratch->lower;
  std::vector<double>& upper_bound = scratch->upper;
  lower_bound.assign(layers, 0.0);
  upper_bound.assign(layers, 0.0);
  for (size_t l = 0; l < layers; ++l) {
    std::vector<Edge>& kept = scratch->edges[l];
    kept.clear();
    if (!present[l]) continue;
    const Footprint* fp = index_->footprint(images[l]);
    SOFFIT_CHECK(fp != nullptr, "image " << images[l] << " has no footprint");
    const auto& poly = fp->polygon;
    double upper = std::numeric_limits<double>::max();
    for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
      const Edge e{poly[j], poly[i]};
      double farthest = 0;
      for (double x : {x0, x1}) {
        for (double y : {y0, y1}) farthest = std::max(farthest, SquaredDistanceToSegment(x, y, e));
      }
      upper = std::min(upper, farthest);
    }
    // Slack for rounding in the bounds: keeping an extra edge never changes the minimum.
    const double limit = upper * (1 + 1e-9) + 1e-9;
    double lower = std::numeric_limits<double>::max();
    for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
      const Edge e{poly[j], poly[i]};
      const double d = SquaredDistanceBoxToSegment(e, x0, y0, x1, y1);
      if (d <= limit) {
        kept.push_back(e);
        lower = std::min(lower, d);
      }
    }
    lower_bound[l] = lower;
    upper_bound[l] = upper;
  }

  // A layer whose border is farther from every pixel of the block than any other layer's is
  // from any: it owns every contested pixel of the block where it is valid, with no distance
  // to compute there (most blocks away from a seam; the per-pixel search below was a sixth
  // of the demo render). The same owner as the search gives, with slack for rounding.
  int dominant = -1;
  for (size_t l = 0; l < layers; ++l) {
    if (present[l] && (dominant < 0 || lower_bound[l] > lower_bound[dominant])) {
      dominant = static_cast<int>(l);
    }
  }
  if (dominant >= 0) {
    const double dominant_floor = lower_bound[dominant] * (1 - 1e-9) - 1e-9;
    for (size_t l = 0; l < layers && dominant >= 0; ++l) {
      if (present[l] && static_cast<int>(l) != dominant &&
          !(dominant_floor > upper_bound[l] * (1 + 1e-9) + 1e-9)) {
        dominant = -1;
      }
    }
  }

  // Per row: the pixels that need distances (contested, and not settled by the dominant
  // layer), then, if any, every present layer's border distance along the whole row at once
  // (the same operations per pixel in the same order as one at a time, so the same bits, but
  // in vector registers: one at a time it was half of this function's time), then each such
  // pixel's owner from them.
  std::vector<double>& dist = scratch->row_distance;
  dist.resize(layers * static_cast<size_t>(block.width));
  std::vector<uint8_t>& need = scratch->row_need;
  need.resize(static_cast<size_t>(block.width));
  for (int64_t j = 0; j < block.height; ++j) {
    const double py = static_cast<double>(block.y + j);
    const int64_t row = (block.y - rect.y + j) * rect.width + (block.x - rect.x);
    bool any = false;
    for (int64_t i = 0; i < block.width; ++i) {
      const size_t k = static_cast<size_t>(row + i);
      need[static_cast<size_t>(i)] = 0;
      const int first = owner[k];
      if (first < 0) continue;
      int count = 0;
      for (size_t l = static_cast<size_t>(first); l < layers && count < 2; ++l)
        count += valid[l][k] != 0;
      if (count < 2) continue;
      if (dominant >= 0 && valid[static_cast<size_t>(dominant)][k] != 0) {
        owner[k] = dominant;
        continue;
      }
      need[static_cast<size_t>(i)] = 1;
      any = true;
    }
    if (!any) continue;
    const double px0 = static_cast<double>(block.x);
    for (size_t l = 0; l < layers; ++l) {
      if (!present[l]) continue;
      double* __restrict d = dist.data() + l * static_cast<size_t>(block.width);
      std::fill_n(d, block.width, std::numeric_limits<double>::max());
      for (const Edge& e : scratch->edges[l]) {
        RowSquaredDistanceToSegment(px0, py, block.width, e, d);
      }
    }
    for (int64_t i = 0; i < block.width; ++i) {
      if (need[static_cast<size_t>(i)] == 0) continue;
      const size_t k = static_cast<size_t>(row + i);
      const int first = owner[k];
      double best = -1;
      int best_layer = first;
      for (size_t l = static_cast<size_t>(first); l < layers; ++l) {
        if (valid[l][k] == 0) continue;
        const double d = dist[l * static_cast<size_t>(block.width) + static_cast<size_t>(i)];
        // Strictly greater: on a tie the earlier layer, i.e. the lower image index, keeps it.
        if (d > best) {
          best = d;
          best_layer = static_cast<int>(l);
        }
      }
      owner[k] = best_layer;
    }
  }
}

}  // namespace soffit
