// A rigid motion of the plane (rotation and translation, no scale), and its least-squares fit
// to point correspondences: how the hierarchy moves a group onto its chained neighbour and a
// strip onto the strip it is aligned to.
// Thread safety: plain values and a pure function.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace soffit {

struct Rigid2d {
  Eigen::Matrix2d rotation = Eigen::Matrix2d::Identity();
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();
  int inliers = 0;   // correspondences the final fit used
  double rms = 0;    // their residual

  Eigen::Vector2d Apply(const Eigen::Vector2d& p) const { return rotation * p + translation; }
};

// dst ~ rotation * src + translation, in the least-squares sense (Kabsch/Umeyama without
// scale). With `robust`, correspondences farther than max(min_threshold, 3 x the median
// residual) are dropped and the fit repeated, a few times. Needs at least two points;
// returns the identity with inliers == 0 otherwise.
Rigid2d FitRigid2d(const std::vector<Eigen::Vector2d>& src,
                   const std::vector<Eigen::Vector2d>& dst, bool robust,
                   double min_threshold = 1.0);

}  // namespace soffit
