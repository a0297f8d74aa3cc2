// The ellipse fit against ellipses with known parameters, and the projective centre of two
// concentric circles against a known homography.
#include "engine/align/ellipse_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "io/pose.h"

namespace soffit {
namespace {

std::vector<Eigen::Vector2d> PointsOn(const Ellipse& e, int n, double noise_px, uint32_t seed,
                                      double arc_rad = 2 * kPi) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  const double c = std::cos(e.angle_rad), s = std::sin(e.angle_rad);
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < n; ++i) {
    const double t = arc_rad * i / n;
    const Eigen::Vector2d local(e.semi_major * std::cos(t), e.semi_minor * std::sin(t));
    const Eigen::Vector2d p =
        e.centre + Eigen::Vector2d(c * local.x() - s * local.y(), s * local.x() + c * local.y());
    // Noise along the normal, as edge points have it.
    const Eigen::Vector2d ln(std::cos(t) / e.semi_major, std::sin(t) / e.semi_minor);
    const Eigen::Vector2d normal =
        Eigen::Vector2d(c * ln.x() - s * ln.y(), s * ln.x() + c * ln.y()).normalized();
    points.push_back(p + noise(rng) * normal);
  }
  return points;
}

TEST(EllipseFitTest, RecoversAnExactEllipseFarFromTheOrigin) {
  // Pixel coordinates in the thousands: the fit normalises, or the scatter matrices lose it.
  const Ellipse truth = EllipseFromParameters({2811.25, 1907.5}, 61.0, 48.5, 0.7);
  const std::optional<Ellipse> fit = FitEllipse(PointsOn(truth, 50, 0.0, 1));
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->centre.x(), 2811.25, 1e-6);
  EXPECT_NEAR(fit->centre.y(), 1907.5, 1e-6);
  EXPECT_NEAR(fit->semi_major, 61.0, 1e-6);
  EXPECT_NEAR(fit->semi_minor, 48.5, 1e-6);
  EXPECT_NEAR(std::remainder(fit->angle_rad - 0.7, kPi), 0.0, 1e-6);
  for (const Eigen::Vector2d& p : PointsOn(truth, 7, 0.0, 2)) {
    EXPECT_NEAR(fit->Distance(p), 0.0, 1e-6);
  }
  // Sampson distance is close to the true distance near the curve, positive outside.
  const Eigen::Vector2d outside = truth.centre + Eigen::Vector2d(std::cos(0.7), std::sin(0.7)) * 62;
  EXPECT_NEAR(fit->Distance(outside), 1.0, 0.02);
}

TEST(EllipseFitTest, NoisyPointsGiveAnUnbiasedCentre) {
  const Ellipse truth = EllipseFromParameters({300.3, 200.7}, 40.0, 38.0, 0.2);
  Eigen::Vector2d mean_error = Eigen::Vector2d::Zero();
  double worst = 0;
  const int trials = 200;
  for (int t = 0; t < trials; ++t) {
    const std::optional<Ellipse> fit = FitEllipse(PointsOn(truth, 250, 0.2, 100 + t));
    ASSERT_TRUE(fit.has_value());
    mean_error += fit->centre - truth.centre;
    worst = std::max(worst, (fit->centre - truth.centre).norm());
  }
  mean_error /= trials;
  // The centre's standard error is about 0.2 * sqrt(2 / 250) = 0.018 px per axis.
  EXPECT_LT(mean_error.norm(), 0.006);
  EXPECT_LT(worst, 0.08);
}

TEST(EllipseFitTest, RobustFitDropsAStretchOfOutliers) {
  const Ellipse truth = EllipseFromParameters({100, 100}, 30.0, 30.0, 0.0);
  std::vector<Eigen::Vector2d> points = PointsOn(truth, 120, 0.1, 7);
  // A crack across a tenth of the edge pulls those points 3 px outwards.
  for (int i = 0; i < 12; ++i) {
    points[i] += 3.0 * (points[i] - truth.centre).normalized();
  }
  const std::optional<Ellipse> plain = FitEllipse(points);
  ASSERT_TRUE(plain.has_value());
  EXPECT_GT((plain->centre - truth.centre).norm(), 0.1);
  const std::optional<RobustEllipseFit> robust = FitEllipseRobust(points, 3.0, 0.3);
  ASSERT_TRUE(robust.has_value());
  EXPECT_LT((robust->ellipse.centre - truth.centre).norm(), 0.05);
  EXPECT_EQ(robust->inliers.size(), 108u);
  EXPECT_EQ(robust->inliers.front(), 12);
  EXPECT_LT(robust->rms_px, 0.15);
}

TEST(EllipseFitTest, TooFewOrCollinearPointsGiveNoEllipse) {
  EXPECT_FALSE(FitEllipse({{0, 0}, {1, 1}, {2, 0}, {3, 1}}).has_value());
  EXPECT_FALSE(FitEllipse({{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}}).has_value());
}

// Two concentric circles on a plane seen by a tilted pinhole: the ellipse centres miss the
// centre's image by pixels; the projective construction hits it.
TEST(EllipseFitTest, ProjectedCentreOfConcentricCirclesIsExactUnderPerspective) {
  const double f = 1000;
  Eigen::Matrix3d k;
  k << f, 0, 320, 0, f, 240, 0, 0, 1;
  // Plane 0.3 m away, tilted 25 degrees about the camera's x axis, centre slightly off axis.
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(DegToRad(25), Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d centre(0.02, -0.01, 0.3);
  Eigen::Matrix3d image_from_plane;  // plane metres (x, y, 1) -> image pixels
  image_from_plane.col(0) = k * rotation.col(0);
  image_from_plane.col(1) = k * rotation.col(1);
  image_from_plane.col(2) = k * centre;
  const Eigen::Vector2d truth = (image_from_plane.col(2) / image_from_plane(2, 2)).head<2>();
  const Eigen::Matrix3d plane_from_image = image_from_plane.inverse();
  auto image_of_circle = [&](double r) {
    const Eigen::Matrix3d c = Eigen::Vector3d(1, 1, -r * r).asDiagonal();
    return Eigen::Matrix3d(plane_from_image.transpose() * c * plane_from_image);
  };
  const std::optional<Eigen::Vector2d> from_exact =
      ProjectedCentreOfConcentricCircles(image_of_circle(0.03), image_of_circle(0.018));
  ASSERT_TRUE(from_exact.has_value());
  EXPECT_LT((*from_exact - truth).norm(), 1e-6);
  // Fit ellipses to exact points of the projected circles, as the detector does.
  auto fit_circle = [&](double r) {
    std::vector<Eigen::Vector2d> points;
    for (int i = 0; i < 200; ++i) {
      const double t = 2 * kPi * i / 200;
      const Eigen::Vector3d p =
          image_from_plane * Eigen::Vector3d(r * std::cos(t), r * std::sin(t), 1);
      points.push_back(p.head<2>() / p.z());
    }
    return FitEllipse(points).value();
  };
  const Ellipse outer_fit = fit_circle(0.03), ring_fit = fit_circle(0.018);
  EXPECT_GT((outer_fit.centre - truth).norm(), 2.0);  // the bias being corrected
  const std::optional<Eigen::Vector2d> projected =
      ProjectedCentreOfConcentricCircles(outer_fit.conic, ring_fit.conic);
  ASSERT_TRUE(projected.has_value());
  EXPECT_LT((*projected - truth).norm(), 1e-6);
  // Circles of equal radius leave no simple eigenvalue.
  EXPECT_FALSE(ProjectedCentreOfConcentricCircles(outer_fit.conic, outer_fit.conic).has_value());
}

}  // namespace
}  // namespace soffit
