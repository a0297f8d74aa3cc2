// The evaluation arithmetic: gauge fits are least-squares optimal, statistics are the
// textbook ones, and an alignment built from the truth scores what it was built to score.
// The truth is rebuilt in memory from the tiny preset (no files).
#include "tools/evaluate/registration_error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "io/canvas.h"
#include "tools/synth/synth_params.h"
#include "tools/synth/synth_scene.h"
#include "tools/synth/synth_truth.h"
#include "tools/synth/truth_alignment.h"

namespace soffit {
namespace {

using ::testing::HasSubstr;

SynthTruth TinyTruth() {
  SynthTruth t;
  t.params = SynthPreset("tiny").value();
  Result<SynthScene> scene = BuildSynthScene(t.params);
  EXPECT_TRUE(scene.ok()) << scene.status().message();
  t.canvas = scene->layout.canvas();
  t.images = ImageTruthOf(scene->layout);
  t.scene = std::move(scene).value();
  return t;
}


// Moves one image's content by `shift` canvas pixels.
void ShiftImage(AlignedImage* im, const Eigen::Vector2d& shift) {
  Eigen::Matrix3d t = Eigen::Matrix3d::Identity();
  t.topRightCorner<2, 1>() = shift;
  im->canvas_from_image = t * im->canvas_from_image;
}

double RigidCost(const std::vector<Eigen::Vector2d>& from, const std::vector<Eigen::Vector2d>& to,
                 const GaugeFit& g) {
  double cost = 0;
  for (size_t i = 0; i < from.size(); ++i) cost += (ApplyGauge(g, from[i]) - to[i]).squaredNorm();
  return cost;
}

// Points and a noisy image of them under a known similarity.
void MakePoints(double scale, std::vector<Eigen::Vector2d>* from, std::vector<Eigen::Vector2d>* to,
                double noise) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-3, 3);
  std::normal_distribution<double> n(0, 1);
  const double theta = DegToRad(0.5);
  Eigen::Matrix2d r;
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d p(10 + u(rng), -4 + 0.2 * u(rng));
    from->push_back(p);
    to->push_back(scale * (r * p) + Eigen::Vector2d(0.37, -1.25) +
                  noise * Eigen::Vector2d(n(rng), n(rng)));
  }
}

TEST(FitGaugeTest, RecoversAKnownRigidTransform) {
  std::vector<Eigen::Vector2d> from, to;
  MakePoints(1.0, &from, &to, 0);
  const GaugeFit g = FitGauge(from, to, GaugeKind::kRigid);
  EXPECT_NEAR(g.rotation_deg, 0.5, 1e-12);
  EXPECT_EQ(g.scale, 1.0);
  EXPECT_NEAR(g.translation_m.x(), 0.37, 1e-12);
  EXPECT_NEAR(g.translation_m.y(), -1.25, 1e-12);
  for (size_t i = 0; i < from.size(); ++i)
    EXPECT_LT((ApplyGauge(g, from[i]) - to[i]).norm(), 1e-12);
}

TEST(FitGaugeTest, IsTheLeastSquaresOptimumUnderNoise) {
  for (GaugeKind kind : {GaugeKind::kRigid, GaugeKind::kSimilarity}) {
    std::vector<Eigen::Vector2d> from, to;
    MakePoints(kind == GaugeKind::kRigid ? 1.0 : 1.7, &from, &to, 0.01);
    const GaugeFit best = FitGauge(from, to, kind);
    const double cost = RigidCost(from, to, best);
    if (kind == GaugeKind::kSimilarity) {
      EXPECT_NEAR(best.scale, 1.7, 3e-3);
    }
    // Every nudge of every free parameter, either way, costs more.
    for (int p = 0; p < (kind == GaugeKind::kRigid ? 3 : 4); ++p) {
      for (double step : {-1e-4, 1e-4}) {
        GaugeFit nudged = best;
        if (p == 0) nudged.rotation_deg += step;
        if (p == 1) nudged.translation_m.x() += step;
        if (p == 2) nudged.translation_m.y() += step;
        if (p == 3) nudged.scale += step;
        EXPECT_GT(RigidCost(from, to, nudged), cost) << GaugeKindName(kind) << " parameter " << p;
      }
    }
  }
}

TEST(ErrorStatsTest, RmsMedianPercentileAndMax) {
  const ErrorStats s = ComputeErrorStats({0.004, 0.001, 0.010, 0.002, 0.003}, 0.0005);
  EXPECT_EQ(s.points, 5);
  EXPECT_NEAR(s.median_mm, 3, 1e-12);
  EXPECT_NEAR(s.median_px, 6, 1e-9);
  EXPECT_NEAR(s.p95_mm, 4 + 0.8 * 6, 1e-12);  // between the 4th and 5th order statistics
  EXPECT_NEAR(s.max_mm, 10, 1e-12);
  EXPECT_NEAR(s.max_px, 20, 1e-9);
  EXPECT_NEAR(s.rms_mm, std::sqrt((1 + 4 + 9 + 16 + 100) / 5.0), 1e-12);
  EXPECT_EQ(ComputeErrorStats({}, 0.0005).points, 0);
}

class EvaluateRegistrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { truth_ = new SynthTruth(TinyTruth()); }
  static void TearDownTestSuite() { delete truth_; }
  static const SynthTruth& truth() { return *truth_; }
  static SynthTruth* truth_;
};
SynthTruth* EvaluateRegistrationTest::truth_ = nullptr;

TEST_F(EvaluateRegistrationTest, TheTruthScoresZero) {
  const Result<RegistrationReport> r =
      EvaluateRegistration(AlignmentFromTruth(truth()), truth(), RegistrationOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->images, static_cast<int>(truth().images.size()));
  EXPECT_EQ(r->placed, r->images);
  EXPECT_EQ(r->unplaced, 0);
  EXPECT_EQ(r->registration.points, 100 * r->images);
  EXPECT_LT(r->absolute.max_px, 1e-9);
  EXPECT_LT(r->registration.max_px, 1e-9);
  EXPECT_EQ(r->gauge.kind, GaugeKind::kRigid);
  EXPECT_NEAR(r->truth_gsd_m, truth().canvas.gsd_m, 0);
  ASSERT_EQ(r->strips.size(), 2u);
  for (const StripDrift& d : r->strips) {
    EXPECT_TRUE(d.defined);
    EXPECT_LT(std::abs(d.slope_px_per_100_frames), 1e-6);
  }
}

TEST_F(EvaluateRegistrationTest, ADifferentlyAnchoredPlaneOfTheSameSurfaceStillCompares) {
  Alignment a = AlignmentFromTruth(truth());
  // The same plane in space, its origin moved along its own axes and the extent with it, so
  // every canvas pixel is the same world point: nothing has moved.
  Plane& p = a.canvas.plane;
  p.origin += 0.1 * p.u_axis - 0.25 * p.v_axis;
  p.u_min -= 0.1;
  p.u_max -= 0.1;
  p.v_min += 0.25;
  p.v_max += 0.25;
  const Result<RegistrationReport> r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_LT(r->absolute.max_px, 1e-6);
}

TEST_F(EvaluateRegistrationTest, DriftAlongAStripShowsAsItsSlope) {
  Alignment a = AlignmentFromTruth(truth());
  for (AlignedImage& im : a.images) {
    if (im.strip == 1) ShiftImage(&im, {0.5 * im.order, 0});
  }
  const Result<RegistrationReport> r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->strips.size(), 2u);
  const StripDrift& s0 = r->strips[0];
  const StripDrift& s1 = r->strips[1];
  EXPECT_EQ(s1.strip, 1);
  EXPECT_GT(s1.slope_px_per_100_frames, 10);
  EXPECT_LT(std::abs(s0.slope_px_per_100_frames), s1.slope_px_per_100_frames / 3);
  EXPECT_EQ(r->max_drift_strip, 1);
  EXPECT_EQ(r->max_drift_slope_px_per_100_frames, s1.slope_px_per_100_frames);
  // The slope is the least-squares line through the strip's per-image means.
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const ImageError& e : r->per_image) {
    if (e.strip != 1) continue;
    n += 1;
    sx += e.order;
    sy += e.mean_px;
    sxx += e.order * e.order;
    sxy += e.order * e.mean_px;
  }
  EXPECT_NEAR(s1.slope_px_per_100_frames, 100 * (n * sxy - sx * sy) / (n * sxx - sx * sx), 1e-9);
}

TEST_F(EvaluateRegistrationTest, PoselessAlignmentIsJudgedUpToASimilarity) {
  Alignment a = AlignmentFromTruth(truth());
  // A pose-less aligner's nominal frame: the canvas in its own pixel units, unrelated to the
  // truth plane's place and scale.
  a.posed = false;
  a.canvas.plane = Plane();
  a.canvas.plane.u_max = static_cast<double>(a.canvas.width);
  a.canvas.plane.v_max = static_cast<double>(a.canvas.height);
  a.canvas.gsd_m = 1.0;
  for (AlignedImage& im : a.images) {
    im.world_from_camera.reset();
    im.world_from_rig.reset();
  }
  const Result<RegistrationReport> r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_FALSE(r->absolute_meaningful);
  EXPECT_EQ(r->gauge.kind, GaugeKind::kSimilarity);
  EXPECT_NEAR(r->gauge.scale, truth().canvas.gsd_m, 1e-12);
  EXPECT_GT(r->absolute.max_px, 100);
  EXPECT_LT(r->registration.max_px, 1e-6);
}

// A pose-less alignment's canvas_from_image maps pixels undistorted by the lens it carries
// (alignment.json's lenses), not by the truth camera: the truth's own homographies with a lens
// of no distortion misplace the distorted photos' content; with the truth's lens written as an
// AlignedLens they score (next to) zero.
TEST_F(EvaluateRegistrationTest, PoselessAlignmentIsJudgedThroughItsOwnLens) {
  Alignment a = AlignmentFromTruth(truth());
  a.posed = false;
  for (AlignedImage& im : a.images) {
    im.world_from_camera.reset();
    im.world_from_rig.reset();
  }
  const std::vector<Camera>& cameras = truth().scene.layout.cameras();
  ASSERT_NE(cameras[0].k1, 0);
  for (size_t c = 0; c < cameras.size(); ++c) {
    a.lenses.push_back({static_cast<int>(c), cameras[c].fx, cameras[c].cx, cameras[c].cy, 0, 0,
                        true});
  }
  const Result<RegistrationReport> none = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_TRUE(none.ok()) << none.status().message();
  EXPECT_GT(none->registration.max_px, 1.0);
  for (AlignedLens& lens : a.lenses) {
    lens.k1 = cameras[lens.camera].k1;
    lens.k2 = cameras[lens.camera].k2;
  }
  const Result<RegistrationReport> own = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_TRUE(own.ok()) << own.status().message();
  // Only the cameras' fy / fx - 1 (up to 5e-4), which an AlignedLens does not carry, remains.
  EXPECT_LT(own->registration.max_px, 0.05);
}

TEST_F(EvaluateRegistrationTest, UnplacedImagesAreCountedNotSampled) {
  Alignment a = AlignmentFromTruth(truth());
  a.images[3].placed = false;
  a.images[3].reason = "no matches";
  a.images[3].canvas_from_image = Eigen::Matrix3d::Identity();
  const Result<RegistrationReport> r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->unplaced, 1);
  EXPECT_EQ(r->placed, r->images - 1);
  EXPECT_EQ(r->registration.points, 100 * (r->images - 1));
  EXPECT_FALSE(r->per_image[3].placed);
  EXPECT_EQ(r->per_image[3].reason, "no matches");
  EXPECT_LT(r->registration.max_px, 1e-9);  // the identity was not sampled
}

TEST_F(EvaluateRegistrationTest, RejectsAlignmentsOfAnotherSurvey) {
  Alignment a = AlignmentFromTruth(truth());
  a.images[2].path = "images/elsewhere.jpg";
  Result<RegistrationReport> r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(),
            "images[2].path: \"images/elsewhere.jpg\", but image 2 of the "
            "truth is \"" +
                truth().images[2].path + "\" (an alignment of another survey?)");

  a = AlignmentFromTruth(truth());
  a.images.pop_back();
  r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(),
              HasSubstr("images: " + std::to_string(truth().images.size() - 1) +
                        " images, but the truth has " + std::to_string(truth().images.size())));

  a = AlignmentFromTruth(truth());
  for (AlignedImage& im : a.images) {
    im.placed = false;
    im.reason = "gave up";
  }
  r = EvaluateRegistration(a, truth(), RegistrationOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "images: no placed image to evaluate");

  RegistrationOptions one;
  one.grid = 1;
  r = EvaluateRegistration(AlignmentFromTruth(truth()), truth(), one);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "--grid: must be at least 2, got 1");
}

}  // namespace
}  // namespace soffit
