// Every cost functor of engine/align: its Jacobian against numeric differentiation (Ceres's
// GradientChecker), and its value where the answer is known.
#include "engine/align/cost_functions.h"

#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace soffit {
namespace {

// A soffit 1.2 m above the rig, canvas at 0.5 mm per pixel.
PlaneFrame TestPlane() {
  Plane p;
  p.origin = Eigen::Vector3d(0, 0, 1.2);
  return PlaneFrame::Of(p, -1.0, -0.5, 0.0005);
}

// The functor's Jacobians (autodiff, through CostFunction::Evaluate) against central
// differences of its residuals, entry by entry. (Ceres's GradientChecker disagreed with both
// on the 8-parameter homography blocks, so the check is spelled out here.)
void ExpectGradientsMatch(const ceres::CostFunction& cost,
                          const std::vector<const double*>& blocks) {
  const int nr = cost.num_residuals();
  const std::vector<int32_t>& sizes = cost.parameter_block_sizes();
  ASSERT_EQ(sizes.size(), blocks.size());
  std::vector<std::vector<double>> values;
  for (size_t b = 0; b < blocks.size(); ++b) values.emplace_back(blocks[b], blocks[b] + sizes[b]);
  auto evaluate = [&](std::vector<double>* residuals, std::vector<std::vector<double>>* jac) {
    std::vector<const double*> ptrs;
    for (const auto& v : values) ptrs.push_back(v.data());
    residuals->assign(nr, 0);
    std::vector<double*> jptrs;
    if (jac != nullptr) {
      jac->clear();
      for (int32_t size : sizes) jac->emplace_back(static_cast<size_t>(nr) * size, 0.0);
      for (auto& j : *jac) jptrs.push_back(j.data());
    }
    ASSERT_TRUE(cost.Evaluate(ptrs.data(), residuals->data(), jac ? jptrs.data() : nullptr));
  };
  std::vector<double> r0;
  std::vector<std::vector<double>> analytic;
  evaluate(&r0, &analytic);
  int checked = 0;
  for (size_t b = 0; b < blocks.size(); ++b) {
    for (int k = 0; k < sizes[b]; ++k) {
      const double x = values[b][k];
      const double h = 1e-6 * std::max(1.0, std::abs(x));
      std::vector<double> plus, minus;
      values[b][k] = x + h;
      evaluate(&plus, nullptr);
      values[b][k] = x - h;
      evaluate(&minus, nullptr);
      values[b][k] = x;
      for (int r = 0; r < nr; ++r) {
        const double numeric = (plus[r] - minus[r]) / (2 * h);
        const double a = analytic[b][static_cast<size_t>(r) * sizes[b] + k];
        EXPECT_NEAR(a, numeric, 1e-5 * std::max(1.0, std::abs(numeric)))
            << "block " << b << " parameter " << k << " residual " << r;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 0);
}

// A rig pose block away from identity, so no Jacobian entry is trivially zero.
std::array<double, 6> SomePose(double seed) {
  return {0.01 * seed, -0.02, 0.015 * seed, 0.1 * seed, -0.05, 0.02};
}

Eigen::Vector3d SomeRay(double x, double y) { return Eigen::Vector3d(x, y, 1.0); }

TEST(CostFunctionsTest, PointPairGradients) {
  const PlaneFrame plane = TestPlane();
  std::unique_ptr<ceres::CostFunction> cost(PointPairCost::Create(
      plane, SomeRay(0.2, -0.1), Eigen::Vector3d(0.1, 0, 0), SomeRay(-0.3, 0.05),
      Eigen::Vector3d(-0.1, 0.02, 0)));
  const auto a = SomePose(1), b = SomePose(-2);
  ExpectGradientsMatch(*cost, {a.data(), b.data()});
}

TEST(CostFunctionsTest, PointPairIsZeroForRaysMeetingOnThePlane) {
  const PlaneFrame plane = TestPlane();
  // Two cameras 0.3 m apart at identity attitude; a surface point both see.
  const Eigen::Vector3d target(0.05, 0.02, 1.2);
  const Eigen::Vector3d ca(0, 0, 0), cb(0.3, 0, 0);
  const double a[6] = {0, 0, 0, ca.x(), ca.y(), ca.z()};
  const double b[6] = {0, 0, 0, cb.x(), cb.y(), cb.z()};
  const PointPairCost cost(plane, (target - ca) / (target - ca).z(), Eigen::Vector3d::Zero(),
                           (target - cb) / (target - cb).z(), Eigen::Vector3d::Zero());
  double r[2];
  ASSERT_TRUE(cost(a, b, r));
  EXPECT_NEAR(r[0], 0, 1e-9);
  EXPECT_NEAR(r[1], 0, 1e-9);
  // Moving B by 1 mm along u shifts its point by 2 canvas pixels.
  const double b_moved[6] = {0, 0, 0, cb.x() + 0.001, cb.y(), cb.z()};
  ASSERT_TRUE(cost(a, b_moved, r));
  EXPECT_NEAR(r[0], -2.0, 1e-9);
  EXPECT_NEAR(r[1], 0, 1e-9);
}

TEST(CostFunctionsTest, RigPointPairGradients) {
  const PlaneFrame plane = TestPlane();
  std::unique_ptr<ceres::CostFunction> cost(RigPointPairCost::Create(
      plane, SomeRay(0.2, -0.1), Eigen::Vector3d(0.1, 0, 0), SomeRay(-0.3, 0.05),
      Eigen::Vector3d(-0.1, 0.02, 0)));
  const auto a = SomePose(0.5);
  ExpectGradientsMatch(*cost, {a.data()});
}

TEST(CostFunctionsTest, PosePriorGradientsAndValue) {
  const Eigen::Matrix3d rough =
      Eigen::AngleAxisd(0.1, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix3d r0 = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix() * rough;
  const Eigen::Vector3d sigma_rot(0.01, 0.02, 0.03), sigma_pos(0.2, 0.03, 0.03);
  std::unique_ptr<ceres::CostFunction> cost(PosePriorCost::Create(
      r0 * rough.transpose(), Eigen::Vector3d(1, 2, 3), sigma_rot, sigma_pos));
  const auto pose = SomePose(1);
  ExpectGradientsMatch(*cost, {pose.data()});

  // exp(w) = Rz(-0.05) undoes r0's offset from the rough rotation: zero rotation error; a
  // 0.2 m offset along x is one sigma.
  const PosePriorCost value(r0 * rough.transpose(), Eigen::Vector3d(1, 2, 3), sigma_rot,
                            sigma_pos);
  const double at[6] = {0, 0, -0.05, 1.2, 2, 3};
  double r[6];
  ASSERT_TRUE(value(at, r));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r[i], 0, 1e-9) << i;
  EXPECT_NEAR(r[3], 1.0, 1e-9);
  EXPECT_NEAR(r[4], 0, 1e-9);
  EXPECT_NEAR(r[5], 0, 1e-9);
}

TEST(CostFunctionsTest, LineSampleGradientsAndValue) {
  const PlaneFrame plane = TestPlane();
  // A line on the soffit along u at v = 0.1 m.
  const Eigen::Vector3d from(-1, 0.1, 1.2), dir(1, 0, 0);
  std::unique_ptr<ceres::CostFunction> cost(LineSampleCost::Create(
      plane, SomeRay(0.1, 0.2), Eigen::Vector3d(0.05, 0, 0), from, dir));
  const auto pose = SomePose(1);
  ExpectGradientsMatch(*cost, {pose.data()});

  // A camera at the origin looking up sees the line through (x, 0.1 / 1.2); 1 mm off it is
  // 2 pixels across.
  const double at[6] = {0, 0, 0, 0, 0, 0};
  const LineSampleCost on(plane, SomeRay(0.3, 0.1 / 1.2), Eigen::Vector3d::Zero(), from, dir);
  double r;
  ASSERT_TRUE(on(at, &r));
  EXPECT_NEAR(r, 0, 1e-9);
  const LineSampleCost off(plane, SomeRay(0.3, 0.101 / 1.2), Eigen::Vector3d::Zero(), from, dir);
  ASSERT_TRUE(off(at, &r));
  EXPECT_NEAR(std::abs(r), 2.0, 1e-9);
}

TEST(CostFunctionsTest, MarkerGradientsAndValue) {
  const PlaneFrame plane = TestPlane();
  const Eigen::Vector3d marker(0.2, -0.1, 1.2);
  std::unique_ptr<ceres::CostFunction> cost(
      MarkerCost::Create(plane, SomeRay(0.1, -0.05), Eigen::Vector3d(0.05, 0, 0), marker, 2.0));
  const auto pose = SomePose(-1);
  ExpectGradientsMatch(*cost, {pose.data()});

  const double at[6] = {0, 0, 0, 0, 0, 0};
  const MarkerCost seen(plane, marker / 1.2, Eigen::Vector3d::Zero(), marker, 2.0);
  double r[2];
  ASSERT_TRUE(seen(at, r));
  EXPECT_NEAR(r[0], 0, 1e-9);
  EXPECT_NEAR(r[1], 0, 1e-9);
}

TEST(CostFunctionsTest, HomographyPointPairGradientsAndValue) {
  std::unique_ptr<ceres::CostFunction> cost(HomographyPointPairCost::Create(
      Eigen::Vector2d(100, 200), Eigen::Vector2d(-50, 30)));
  const double ha[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-4, -2e-4};
  const double hb[8] = {0.98, -0.03, 150, 0.02, 1.02, 170, -1e-4, 3e-4};
  ExpectGradientsMatch(*cost, {ha, hb});

  // Identity for A and a translation by (150, 170) for B map the points together.
  const double ia[8] = {1, 0, 0, 0, 1, 0, 0, 0};
  const double tb[8] = {1, 0, 150, 0, 1, 170, 0, 0};
  const HomographyPointPairCost value(Eigen::Vector2d(100, 200), Eigen::Vector2d(-50, 30));
  double r[2];
  ASSERT_TRUE(value(ia, tb, r));
  EXPECT_NEAR(r[0], 0, 1e-12);
  EXPECT_NEAR(r[1], 0, 1e-12);
}

TEST(CostFunctionsTest, HomographyImagePointPairGradientsAndValue) {
  const Eigen::Vector2d pa(100, 200), pb(-50, 30);
  std::unique_ptr<ceres::CostFunction> cost(HomographyImagePointPairCost::Create(pa, pb));
  const double ha[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-4, -2e-4};
  const double hb[8] = {0.98, -0.03, 150, 0.02, 1.02, 170, -1e-4, 3e-4};
  ExpectGradientsMatch(*cost, {ha, hb});

  // A mismatch of (3, 4) canvas pixels under unit-scale maps is 5 image pixels; the same
  // mismatch on a canvas drawn at half the scale is still 5 image pixels, where the canvas
  // residual would have halved.
  const HomographyImagePointPairCost value(pa, pb);
  double r[2];
  const double ia[8] = {1, 0, 0, 0, 1, 0, 0, 0};
  const double tb[8] = {1, 0, 153, 0, 1, 174, 0, 0};
  ASSERT_TRUE(value(ia, tb, r));
  EXPECT_NEAR(r[0], -3, 1e-12);
  EXPECT_NEAR(r[1], -4, 1e-12);
  const double half_a[8] = {0.5, 0, 0, 0, 0.5, 0, 0, 0};
  const double half_b[8] = {0.5, 0, 76.5, 0, 0.5, 87, 0, 0};
  ASSERT_TRUE(value(half_a, half_b, r));
  EXPECT_NEAR(r[0], -3, 1e-12);
  EXPECT_NEAR(r[1], -4, 1e-12);
}

TEST(CostFunctionsTest, HomographyLensPointPairGradientsAndValue) {
  const RadialLensFrame frame{Eigen::Vector2d(1499.5, 999.5), 1802.8};
  const Eigen::Vector2d pa(2800, 1900), pb(300, 150);
  std::unique_ptr<ceres::CostFunction> cost(HomographyLensPointPairCost::Create(pa, pb, frame));
  const double ha[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-5, -2e-5};
  const double hb[8] = {0.98, -0.03, 2500, 0.02, 1.02, 1700, -1e-5, 3e-5};
  const double lens[4] = {-0.05, 0.01, 7.5, -3.25};
  ExpectGradientsMatch(*cost, {ha, hb, lens});

  // The undistortion inverts Camera's radial model: a point distorted by a camera with
  // fx = fy = radius comes back to where it was, and with both maps the identity the residual
  // is the distance of the undistorted points.
  Camera camera;
  camera.fx = camera.fy = frame.radius;
  camera.cx = frame.centre.x() + lens[2];
  camera.cy = frame.centre.y() + lens[3];
  camera.k1 = lens[0];
  camera.k2 = lens[1];
  const Eigen::Vector2d ua(2900, 1950), ub(2700, 1800);
  const HomographyLensPointPairCost value(camera.DistortPixel(ua), camera.DistortPixel(ub), frame);
  const double identity[8] = {1, 0, 0, 0, 1, 0, 0, 0};
  double r[2];
  ASSERT_TRUE(value(identity, identity, lens, r));
  EXPECT_NEAR(r[0], (ua - ub).x(), 1e-9);
  EXPECT_NEAR(r[1], (ua - ub).y(), 1e-9);
  // With no distortion it is HomographyImagePointPairCost.
  const double none[4] = {0, 0, 0, 0};
  const HomographyImagePointPairCost plain(pa, pb);
  double r_plain[2];
  ASSERT_TRUE(plain(ha, hb, r_plain));
  const HomographyLensPointPairCost lensless(pa, pb, frame);
  ASSERT_TRUE(lensless(ha, hb, none, r));
  EXPECT_NEAR(r[0], r_plain[0], 1e-12);
  EXPECT_NEAR(r[1], r_plain[1], 1e-12);
}

TEST(CostFunctionsTest, HomographyTwoLensPointPairGradientsAndValue) {
  const RadialLensFrame fa{Eigen::Vector2d(1499.5, 999.5), 1802.8};
  const RadialLensFrame fb{Eigen::Vector2d(999.5, 749.5), 1250.0};
  const Eigen::Vector2d pa(2800, 1900), pb(100, 50);
  std::unique_ptr<ceres::CostFunction> cost(
      HomographyTwoLensPointPairCost::Create(pa, pb, fa, fb));
  const double ha[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-5, -2e-5};
  const double hb[8] = {0.98, -0.03, 2500, 0.02, 1.02, 1700, -1e-5, 3e-5};
  const double lens_a[4] = {-0.05, 0.01, 7.5, -3.25}, lens_b[4] = {0.03, -0.02, -4, 2};
  ExpectGradientsMatch(*cost, {ha, hb, lens_a, lens_b});

  // Each point is undistorted with its own camera's lens: swapping the lenses changes it.
  const HomographyTwoLensPointPairCost value(pa, pb, fa, fb);
  const HomographyLensPointPairCost shared_a(pa, pb, fa);
  double r[2], r_other[2];
  ASSERT_TRUE(value(ha, hb, lens_a, lens_b, r));
  ASSERT_TRUE(value(ha, hb, lens_b, lens_a, r_other));
  EXPECT_GT(std::abs(r[0] - r_other[0]) + std::abs(r[1] - r_other[1]), 1.0);
  // With one lens and one frame it is the one-camera functor.
  const HomographyTwoLensPointPairCost same(pa, pb, fa, fa);
  double r_shared[2];
  ASSERT_TRUE(same(ha, hb, lens_a, lens_a, r));
  ASSERT_TRUE(shared_a(ha, hb, lens_a, r_shared));
  EXPECT_NEAR(r[0], r_shared[0], 1e-12);
  EXPECT_NEAR(r[1], r_shared[1], 1e-12);
}

TEST(CostFunctionsTest, LensCentrePriorGradientsAndValue) {
  std::unique_ptr<ceres::CostFunction> cost(LensCentrePriorCost::Create(36.0));
  const double lens[4] = {-0.05, 0.01, 7.5, -3.25};
  ExpectGradientsMatch(*cost, {lens});
  // Only the centre's offset counts, in sigmas; k1 and k2 are free.
  const LensCentrePriorCost value(36.0);
  double r[2];
  ASSERT_TRUE(value(lens, r));
  EXPECT_NEAR(r[0], 7.5 / 36, 1e-15);
  EXPECT_NEAR(r[1], -3.25 / 36, 1e-15);
}

TEST(CostFunctionsTest, HomographyDistortionGradientsAndValue) {
  std::unique_ptr<ceres::CostFunction> cost(HomographyDistortionCost::Create(100.0, 1.0, 3000));
  const double h[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-5, -2e-5};
  ExpectGradientsMatch(*cost, {h});

  // A pure translation is undistorted; a 1% stretch along x costs sqrt(alpha) * 0.01.
  const HomographyDistortionCost value(100.0, 1.0, 3000);
  const double translation[8] = {1, 0, 40, 0, 1, -7, 0, 0};
  double r[6];
  ASSERT_TRUE(value(translation, r));
  for (double x : r) EXPECT_NEAR(x, 0, 1e-12);
  const double stretched[8] = {1.01, 0, 40, 0, 1, -7, 0, 0};
  ASSERT_TRUE(value(stretched, r));
  EXPECT_NEAR(r[0], 0.1, 1e-12);
}

TEST(CostFunctionsTest, HomographyShapeGradientsAndValue) {
  std::unique_ptr<ceres::CostFunction> cost(HomographyShapeCost::Create(1e4, 3000));
  const double h[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-5, -2e-5};
  ExpectGradientsMatch(*cost, {h});

  // A similarity (scaled, rotated, moved) has no shape error; a shear has.
  const HomographyShapeCost value(1e4, 3000);
  const double c = 1.02 * std::cos(0.1), s = 1.02 * std::sin(0.1);
  const double similarity[8] = {c, -s, 40, s, c, -7, 0, 0};
  double r[4];
  ASSERT_TRUE(value(similarity, r));
  for (double x : r) EXPECT_NEAR(x, 0, 1e-12);
  const double sheared[8] = {1, 0.01, 0, 0, 1, 0, 0, 0};
  ASSERT_TRUE(value(sheared, r));
  EXPECT_NEAR(r[1], 1.0, 1e-12);
}

// A homography (8-parameter block) that, about `centre`, is the similarity (scale, angle,
// translation) followed by the perspective (px, py): what a tilted pinhole gives.
std::vector<double> CentredHomography(const Eigen::Vector2d& centre, double scale, double angle,
                                      const Eigen::Vector2d& translation, double px, double py) {
  Eigen::Matrix3d g = Eigen::Matrix3d::Identity();
  g.topLeftCorner<2, 2>() << scale * std::cos(angle), -scale * std::sin(angle),
      scale * std::sin(angle), scale * std::cos(angle);
  g.topRightCorner<2, 1>() = translation;
  Eigen::Matrix3d perspective = Eigen::Matrix3d::Identity();
  perspective(2, 0) = px;
  perspective(2, 1) = py;
  Eigen::Matrix3d to_centre = Eigen::Matrix3d::Identity();
  to_centre.topRightCorner<2, 1>() = -centre;
  Eigen::Matrix3d h = g * perspective * to_centre;
  h /= h(2, 2);
  return {h(0, 0), h(0, 1), h(0, 2), h(1, 0), h(1, 1), h(1, 2), h(2, 0), h(2, 1)};
}

TEST(CostFunctionsTest, HomographyFramePriorGradientsAndValue) {
  const Eigen::Vector2d centre(1499.5, 999.5);
  std::unique_ptr<ceres::CostFunction> cost(
      HomographyFramePriorCost::Create(centre, 1802.6, 1e-4, 0.05));
  const double h[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-5, -2e-5};
  const double some_shape[2] = {3e-4, -1e-4};
  ExpectGradientsMatch(*cost, {h, some_shape});

  // A tilted frame far out on the canvas: similarity about the centre, then perspective.
  // Its shear and aspect there are nil even though the homography about pixel (0, 0) has
  // both; its perspective is charged as the relative scale change at the radius.
  const HomographyFramePriorCost value(centre, 1802.6, 1e-4, 0.05);
  const double no_shape[2] = {0, 0};
  const std::vector<double> tilted =
      CentredHomography(centre, 1.013, 0.2, Eigen::Vector2d(12000, -800), 4e-6, -2e-6);
  ASSERT_GT(std::abs(tilted[0] - tilted[4]), 1e-3);  // the old, uncentred reading: a stretch
  double r[4];
  ASSERT_TRUE(value(tilted.data(), no_shape, r));
  EXPECT_NEAR(r[0], 0, 1e-6);
  EXPECT_NEAR(r[1], 0, 1e-6);
  EXPECT_NEAR(r[2], 4e-6 * 1802.6 / 0.05, 1e-9);
  EXPECT_NEAR(r[3], -2e-6 * 1802.6 / 0.05, 1e-9);

  // A shear of 1e-4 about the centre costs one sigma...
  const double sheared[8] = {1, 1e-4, 0, 0, 1, 0, 0, 0};
  ASSERT_TRUE(value(sheared, no_shape, r));
  EXPECT_NEAR(r[1], 1.0, 1e-9);
  EXPECT_NEAR(r[0], 0, 1e-12);
  // ...unless its camera's pixels have that skew: then nothing.
  const double skewed_camera[2] = {0, 1e-4};
  ASSERT_TRUE(value(sheared, skewed_camera, r));
  EXPECT_NEAR(r[1], 0, 1e-12);

  // A camera whose fy/fx is 1.0005, seen through a similarity about its centre: every one of
  // its frames is 5 sigmas off a shape of none, and square on with its own.
  const double t = 0.3, scale = 0.98;  // radians
  Eigen::Matrix3d g = Eigen::Matrix3d::Identity(), pixels = Eigen::Matrix3d::Identity();
  g.topLeftCorner<2, 2>() << scale * std::cos(t), -scale * std::sin(t), scale * std::sin(t),
      scale * std::cos(t);
  g.topRightCorner<2, 1>() = Eigen::Vector2d(-400, 2500);
  pixels(1, 1) = 1.0005;
  Eigen::Matrix3d to_centre = Eigen::Matrix3d::Identity();
  to_centre.topRightCorner<2, 1>() = -centre;
  const Eigen::Matrix3d stretched = g * pixels * to_centre;
  const double hs[8] = {stretched(0, 0), stretched(0, 1), stretched(0, 2), stretched(1, 0),
                        stretched(1, 1), stretched(1, 2), stretched(2, 0), stretched(2, 1)};
  ASSERT_TRUE(value(hs, no_shape, r));
  EXPECT_NEAR(std::hypot(r[0], r[1]), scale * 5.0, 0.01);
  // Its shape, as the prior reads it: J00 - J11 and J01 + J10 of the scaled rotation times
  // diag(1, 1.0005).
  const double own[2] = {scale * (std::cos(t) - 1.0005 * std::cos(t)),
                         scale * (-1.0005 * std::sin(t) + std::sin(t))};
  ASSERT_TRUE(value(hs, own, r));
  EXPECT_NEAR(r[0], 0, 1e-6);
  EXPECT_NEAR(r[1], 0, 1e-6);
}

TEST(CostFunctionsTest, HomographyCentreScaleRotationGradientsAndValue) {
  const Eigen::Vector2d centre(319.5, 239.5);
  std::unique_ptr<ceres::CostFunction> cost(
      HomographyCentreScaleRotationCost::Create(centre, 1e-3));
  const double h[8] = {1.01, 0.02, 5, -0.01, 0.99, -3, 1e-5, -2e-5};
  ExpectGradientsMatch(*cost, {h});

  // Moved and tilted, but unit scale and no rotation at its centre: no cost. Scaled by
  // 1.001: one sigma. Stretched along x and shrunk along y as much, or sheared: no cost
  // (the frame priors and the camera's shape hold those).
  const HomographyCentreScaleRotationCost value(centre, 1e-3);
  double r[2];
  const std::vector<double> tilted =
      CentredHomography(centre, 1.0, 0.0, Eigen::Vector2d(50, 20), 1e-5, 3e-6);
  ASSERT_TRUE(value(tilted.data(), r));
  for (double x : r) EXPECT_NEAR(x, 0, 1e-9);
  const std::vector<double> scaled =
      CentredHomography(centre, 1.001, 0.0, Eigen::Vector2d(50, 20), 0, 0);
  ASSERT_TRUE(value(scaled.data(), r));
  EXPECT_NEAR(r[0], 1.0, 1e-9);
  EXPECT_NEAR(r[1], 0, 1e-9);
  const double stretched[8] = {1.002, 3e-4, 0, 3e-4, 0.998, 0, 0, 0};
  ASSERT_TRUE(value(stretched, r));
  EXPECT_NEAR(r[0], 0, 1e-9);
  EXPECT_NEAR(r[1], 0, 1e-9);
  const std::vector<double> turned =
      CentredHomography(centre, 1.0, 0.01, Eigen::Vector2d(0, 0), 0, 0);
  ASSERT_TRUE(value(turned.data(), r));
  EXPECT_NEAR(r[1], std::sin(0.01) / 1e-3, 1e-6);
}

}  // namespace
}  // namespace soffit
