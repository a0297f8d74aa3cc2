// Robust homography estimation for the matcher (internal to engine/match): RANSAC, then a
// least-squares refit on the inliers, and a plausibility test for the result.
//
// Why the refit: RANSAC's model comes from four points (OpenCV polishes it on its own inlier
// set); refitting on the inliers of the polished model, twice, lets points that were just
// outside the first consensus rejoin and gives the least-squares homography of the final set,
// which is what sub-pixel accuracy needs.
// Thread safety: pure functions; deterministic (OpenCV's RANSAC uses a fixed seed).
#pragma once

#include <vector>

#include <Eigen/Core>

namespace soffit {

struct HomographyFit {
  bool ok = false;
  Eigen::Matrix3d dst_from_src = Eigen::Matrix3d::Identity();  // normalised: (2, 2) == 1
  std::vector<int> inliers;                                    // indices into the input, ascending
  double rms_px = 0;  // inliers' transfer error |H src - dst|
};

// `threshold_px` bounds an inlier's transfer error in dst. Needs at least 4 pairs.
HomographyFit FitHomographyRansac(const std::vector<Eigen::Vector2d>& src,
                                  const std::vector<Eigen::Vector2d>& dst, double threshold_px,
                                  int max_iterations, double confidence);

// Transfer error of one pair, or +inf when src maps to infinity.
double TransferError(const Eigen::Matrix3d& dst_from_src, const Eigen::Vector2d& src,
                     const Eigen::Vector2d& dst);

// False for homographies no real pair of overlapping photos of a surface produces: the
// src frame (width x height) folded, mirrored, sent through infinity, or scaled by more than
// `max_scale` (area ratio max_scale^2) either way.
bool IsPlausibleHomography(const Eigen::Matrix3d& dst_from_src, int src_width, int src_height,
                           double max_scale = 4.0);

}  // namespace soffit
