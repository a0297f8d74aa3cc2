// RANSAC line fit (Fischler and Bolles) for the STRUM block detector: the line through the
// most points within `inlier_distance`, refined by total least squares on its inliers.
//
// Hypotheses are point pairs: every pair when there are at most `max_iterations` of them (a
// 15x15 block's 10th percentile is about 23 points, 253 pairs), otherwise `max_iterations`
// pairs drawn by a splitmix64 generator from `seed`, so a fit is a pure function of its input.
// The best hypothesis has the most inliers; ties go to the smaller sum of squared distances.
//
// Thread safety: a pure function. Memory: O(points).
#pragma once

#include <cmath>
#include <cstdint>
#include <span>

namespace soffit {

struct Point2f {
  float x = 0;
  float y = 0;
};

struct RansacLineOptions {
  double inlier_distance = 1.0;  // px
  int max_iterations = 300;      // pair hypotheses
};

struct RansacLine {
  bool valid = false;  // false with fewer than 2 distinct points
  // The line through `point` along the unit vector `direction`.
  double px = 0, py = 0;
  double dx = 1, dy = 0;
  int inliers = 0;

  double Distance(double x, double y) const { return std::abs((x - px) * dy - (y - py) * dx); }
};

RansacLine FitLineRansac(std::span<const Point2f> points, const RansacLineOptions& options,
                         uint64_t seed);

}  // namespace soffit
