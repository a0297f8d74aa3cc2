#include "engine/crack/ransac_line.h"

#include <cmath>
#include <limits>
#include <vector>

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

// Branch-free over structure-of-arrays coordinates so the compiler vectorises it: RANSAC
// spends nearly all its time here.
Score Evaluate(const std::vector<float>& xs, const std::vector<float>& ys, float px, float py,
               float dx, float dy, float t) {
  int inliers = 0;
  float sse = 0;
  const size_t n = xs.size();
  for (size_t i = 0; i < n; ++i) {
    const float d = (xs[i] - px) * dy - (ys[i] - py) * dx;
    const float d2 = d * d;
    const bool in = d2 <= t * t;
    inliers += in ? 1 : 0;
    sse += in ? d2 : 0.f;
  }
  Score s;
  s.inliers = inliers;
  s.sse = sse;
  return s;
}

}  // namespace

RansacLine FitLineRansac(std::span<const Point2f> points, const RansacLineOptions& options,
                         uint64_t seed) {
  RansacLine best;
  const size_t n = points.size();
  if (n < 2) return best;
  const float t = static_cast<float>(options.inlier_distance);
  std::vector<float> xs(n), ys(n);
  for (size_t i = 0; i < n; ++i) {
    xs[i] = points[i].x;
    ys[i] = points[i].y;
  }
  Score best_score;
  float bx = 0, by = 0, bdx = 1, bdy = 0;
  auto consider = [&](size_t i, size_t j) {
    const float dx = xs[j] - xs[i], dy = ys[j] - ys[i];
    const float len = std::sqrt(dx * dx + dy * dy);
    if (len < 1e-6f) return;
    const Score s = Evaluate(xs, ys, xs[i], ys[i], dx / len, dy / len, t);
    if (s.Better(best_score)) {
      best_score = s;
      bx = xs[i];
      by = ys[i];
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

  // Refinement: total least squares (centroid and principal direction) on the points within
  // half the inlier distance, twice, the second time around the first fit. The tighter band
  // keeps outliers that happen to lie near the line from tilting it.
  const float t_fit = 0.5f * t;
  double cx = bx, cy = by, dx = bdx, dy = bdy;
  for (int pass = 0; pass < 2; ++pass) {
    const float fx = static_cast<float>(cx), fy = static_cast<float>(cy);
    const float fdx = static_cast<float>(dx), fdy = static_cast<float>(dy);
    auto near = [&](size_t i) {
      const float d = (xs[i] - fx) * fdy - (ys[i] - fy) * fdx;
      return d * d <= t_fit * t_fit;
    };
    double sx = 0, sy = 0;
    int m = 0;
    for (size_t i = 0; i < n; ++i) {
      if (near(i)) {
        sx += xs[i];
        sy += ys[i];
        ++m;
      }
    }
    if (m < 2) break;
    const double mx = sx / m, my = sy / m;
    double sxx = 0, sxy = 0, syy = 0;
    for (size_t i = 0; i < n; ++i) {
      if (near(i)) {
        const double ex = xs[i] - mx, ey = ys[i] - my;
        sxx += ex * ex;
        sxy += ex * ey;
        syy += ey * ey;
      }
    }
    if (sxx + syy < 1e-12) break;
    // Major axis of [[sxx, sxy], [sxy, syy]]: angle 0.5 * atan2(2 sxy, sxx - syy).
    const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
    cx = mx;
    cy = my;
    dx = std::cos(angle);
    dy = std::sin(angle);
  }
  best.valid = true;
  best.px = cx;
  best.py = cy;
  best.dx = dx;
  best.dy = dy;
  best.inliers = Evaluate(xs, ys, static_cast<float>(cx), static_cast<float>(cy),
                          static_cast<float>(dx), static_cast<float>(dy), t)
                     .inliers;
  return best;
}

}  // namespace soffit
