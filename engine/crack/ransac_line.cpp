#include "engine/crack/ransac_line.h"

#include <cmath>
#include <limits>

namespace soffit {
namespace {

uint64_t SplitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

struct Score {
  int inliers = -1;
  double sse = std::numeric_limits<double>::infinity();
  bool Better(const Score& o) const {
    return inliers > o.inliers || (inliers == o.inliers && sse < o.sse);
  }
};

Score Evaluate(std::span<const Point2f> pts, double px, double py, double dx, double dy,
               double t) {
  Score s;
  s.inliers = 0;
  s.sse = 0;
  for (const Point2f& p : pts) {
    const double d = std::abs((p.x - px) * dy - (p.y - py) * dx);
    if (d <= t) {
      ++s.inliers;
      s.sse += d * d;
    }
  }
  return s;
}

}  // namespace

RansacLine FitLineRansac(std::span<const Point2f> points, const RansacLineOptions& options,
                         uint64_t seed) {
  RansacLine best;
  const size_t n = points.size();
  if (n < 2) return best;
  const double t = options.inlier_distance;
  Score best_score;
  double bx = 0, by = 0, bdx = 1, bdy = 0;
  auto consider = [&](size_t i, size_t j) {
    const double dx = points[j].x - points[i].x, dy = points[j].y - points[i].y;
    const double len = std::sqrt(dx * dx + dy * dy);
    if (len < 1e-9) return;
    const Score s = Evaluate(points, points[i].x, points[i].y, dx / len, dy / len, t);
    if (s.Better(best_score)) {
      best_score = s;
      bx = points[i].x;
      by = points[i].y;
      bdx = dx / len;
      bdy = dy / len;
    }
  };
  const uint64_t pairs = static_cast<uint64_t>(n) * (n - 1) / 2;
  if (pairs <= static_cast<uint64_t>(options.max_iterations)) {
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = i + 1; j < n; ++j) consider(i, j);
    }
  } else {
    uint64_t state = seed;
    for (int it = 0; it < options.max_iterations; ++it) {
      const size_t i = SplitMix64(state) % n;
      size_t j = SplitMix64(state) % (n - 1);
      if (j >= i) ++j;
      consider(i, j);
    }
  }
  if (best_score.inliers < 2) return best;

  // Total least squares on the inliers: centroid and principal direction.
  double sx = 0, sy = 0;
  int m = 0;
  for (const Point2f& p : points) {
    if (std::abs((p.x - bx) * bdy - (p.y - by) * bdx) <= t) {
      sx += p.x;
      sy += p.y;
      ++m;
    }
  }
  const double cx = sx / m, cy = sy / m;
  double sxx = 0, sxy = 0, syy = 0;
  for (const Point2f& p : points) {
    if (std::abs((p.x - bx) * bdy - (p.y - by) * bdx) <= t) {
      const double ex = p.x - cx, ey = p.y - cy;
      sxx += ex * ex;
      sxy += ex * ey;
      syy += ey * ey;
    }
  }
  // Major axis of [[sxx, sxy], [sxy, syy]]: angle 0.5 * atan2(2 sxy, sxx - syy).
  double dx = bdx, dy = bdy;
  if (sxx + syy > 1e-12) {
    const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
    dx = std::cos(angle);
    dy = std::sin(angle);
  }
  best.valid = true;
  best.px = cx;
  best.py = cy;
  best.dx = dx;
  best.dy = dy;
  best.inliers = Evaluate(points, cx, cy, dx, dy, t).inliers;
  return best;
}

}  // namespace soffit
