// Ellipses from edge points: a direct least-squares conic fit with outlier rejection, and the
// geometry the marker detector needs from the fitted conics.
//
// A conic is the symmetric 3x3 matrix C with p~' C p~ = 0 for the points p~ = (x, y, 1) on it
// (the scale of C is arbitrary). The fit is Fitzgibbon's ellipse-specific direct least squares
// in the numerically stable form of Halir and Flusser (1998), on points shifted and scaled to
// unit spread first; it always returns an ellipse, never a hyperbola. Distances are Sampson's
// first-order geometric distance |Q(p)| / |grad Q(p)|, which for the sub-pixel residuals of a
// good fit is the orthogonal distance to within a few per cent.
//
// Thread safety: free functions without shared state. Memory: O(number of points).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <optional>
#include <vector>

namespace soffit {

struct Ellipse {
  Eigen::Matrix3d conic = Eigen::Matrix3d::Zero();  // normalised to unit Frobenius norm
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double semi_major = 0;
  double semi_minor = 0;
  double angle_rad = 0;  // of the major axis, from +x towards +y

  double mean_radius() const { return std::sqrt(semi_major * semi_minor); }
  // Signed Sampson distance of `p` (positive outside).
  double Distance(const Eigen::Vector2d& p) const;
};

// The direct least-squares ellipse through `points` (at least 5, not all on a line); nullopt
// when they admit no ellipse (collinear, too few, or numerically degenerate).
std::optional<Ellipse> FitEllipse(const std::vector<Eigen::Vector2d>& points);

// An ellipse from the centre, semi-axes and angle (for tests and initial guesses).
Ellipse EllipseFromParameters(const Eigen::Vector2d& centre, double semi_major, double semi_minor,
                              double angle_rad);

struct RobustEllipseFit {
  Ellipse ellipse;
  std::vector<int> inliers;  // indices into the points, ascending
  double rms_px = 0;         // of the inliers' distances
};

// FitEllipse, then a few rounds of dropping points farther than
// max(`sigmas` x the robust spread of the distances, `min_threshold_px`) and refitting.
// nullopt when fewer than five points survive or the fit degenerates.
std::optional<RobustEllipseFit> FitEllipseRobust(const std::vector<Eigen::Vector2d>& points,
                                                 double sigmas, double min_threshold_px);

// The image of the common centre of two concentric circles on a plane, from their images (any
// two conics that are images of concentric circles under one homography, in undistorted
// pixels). Under perspective an ellipse's centre is not the image of the circle's centre; this
// is: with C_i = H^-T diag(1, 1, -r_i^2) H^-1, inv(C_1) C_2 = H diag(1, 1, r_2^2 / r_1^2) H^-1,
// whose eigenvector for the simple eigenvalue is H (0, 0, 1), the centre's image. nullopt when
// the simple eigenvalue is not well separated (radii too alike) or not real.
std::optional<Eigen::Vector2d> ProjectedCentreOfConcentricCircles(const Eigen::Matrix3d& conic_a,
                                                                  const Eigen::Matrix3d& conic_b);

}  // namespace soffit
