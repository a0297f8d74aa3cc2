// The marker detector on two kinds of data:
//   - an analytic marker rendered through a distorting lens onto a plane, fronto-parallel and
//     tilted, where the centre's image is known exactly (and the perspective bias of ellipse
//     centres is large enough to see);
//   - the synthetic survey (`soffit synth --preset tiny` with 6 cm markers every 0.2 m, so
//     that most frames hold one or two, some cut by the frame border), against the truth's
//     markers.json and canvas_from_image, with the true and with the rough poses.
#include "engine/align/marker_detector.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "engine/match/gray_image.h"
#include "io/atomic_file.h"
#include "io/canvas.h"
#include "io/status.h"
#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

// ---------------------------------------------------------------------------------------------
// Analytic marker

Camera TestCamera() {
  Camera c;
  c.id = "test";
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 1000;
  c.cx = 322.5;
  c.cy = 236.0;
  c.k1 = -0.08;
  c.k2 = 0.02;
  return c;
}

struct AnalyticScene {
  Camera camera = TestCamera();
  Pose world_from_camera;  // identity: the camera frame is the world frame
  Marker marker;
  GrayImage image;
  Eigen::Vector2d truth_undistorted = Eigen::Vector2d::Zero();
};

// A marker of radius 3 cm (100 px) on a plane 0.3 m in front of the camera, its centre seen at
// `centre_in_image` (undistorted pixels), the plane tilted by `tilt_deg` about the camera's x
// axis. Each pixel averages 4 x 4 rays through the lens (so edges are anti-aliased as in the
// synthetic survey), on a mid-grey background, plus Gaussian noise of 2 grey levels.
AnalyticScene RenderMarker(const Eigen::Vector2d& centre_in_image, double tilt_deg) {
  AnalyticScene s;
  const double depth = 0.3;
  const double radius = 0.03;
  const Eigen::Vector3d centre((centre_in_image.x() - s.camera.cx) / s.camera.fx * depth,
                               (centre_in_image.y() - s.camera.cy) / s.camera.fy * depth, depth);
  const Eigen::Matrix3d plane_axes =
      Eigen::AngleAxisd(DegToRad(tilt_deg), Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d normal = plane_axes.col(2);
  s.marker = Marker{"analytic", centre, 2 * radius};
  s.truth_undistorted = centre_in_image;
  s.image = GrayImage(s.camera.width, s.camera.height);
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 2.0);
  const Eigen::Vector2d centre_distorted = s.camera.DistortPixel(centre_in_image);
  const double reach = 1.6 * radius / depth * s.camera.fx / std::cos(DegToRad(tilt_deg));
  auto reflectance = [&](const Eigen::Vector2d& pixel) {
    const Eigen::Vector3d ray = s.camera.RayThroughPixel(pixel);
    const Eigen::Vector3d on_plane = ray * (normal.dot(centre) / normal.dot(ray));
    const Eigen::Vector3d local = plane_axes.transpose() * (on_plane - centre);
    const double rho = local.head<2>().norm() / radius;
    if (rho > 1) return 0.45;
    if (rho > 0.6) return 0.04;
    if (rho > 0.15) return 0.82;
    return 0.04;
  };
  for (int y = 0; y < s.camera.height; ++y) {
    uint8_t* row = s.image.mutable_row(y);
    for (int x = 0; x < s.camera.width; ++x) {
      double r = 0.45;
      if ((Eigen::Vector2d(x, y) - centre_distorted).norm() < reach) {
        r = 0;
        for (int i = 0; i < 4; ++i) {
          for (int j = 0; j < 4; ++j) {
            r += reflectance({x + (i + 0.5) / 4 - 0.5, y + (j + 0.5) / 4 - 0.5}) / 16;
          }
        }
      }
      row[x] = static_cast<uint8_t>(std::clamp(std::lround(20 + 200 * r + noise(rng)), 0L, 255L));
    }
  }
  return s;
}

TEST(MarkerDetectorTest, FindsAnAnalyticMarkerToAFewHundredthsOfAPixel) {
  for (const Eigen::Vector2d& at : {Eigen::Vector2d(320.3, 240.6), Eigen::Vector2d(170.8, 130.2),
                                    Eigen::Vector2d(480.1, 350.7)}) {
    const AnalyticScene s = RenderMarker(at, 0.0);
    std::vector<MarkerAttempt> attempts;
    const std::vector<MarkerDetection> d =
        DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {s.marker},
                      MarkerDetectorOptions{}, &attempts);
    ASSERT_EQ(d.size(), 1u) << MarkerOutcomeName(attempts[0].outcome);
    const double error = (d[0].centre_undistorted - s.truth_undistorted).norm();
    std::printf(
        "  analytic at (%.1f, %.1f): error %.3f px, radius %.2f px (expected %.2f), "
        "residual %.3f px, %d edge points\n",
        at.x(), at.y(), error, d[0].radius_px, d[0].expected_radius_px, d[0].ellipse_residual_px,
        d[0].edge_points);
    EXPECT_LT(error, 0.05);
    EXPECT_NEAR(d[0].radius_px, 100.0, 1.0);
    EXPECT_NEAR(d[0].expected_radius_px, 100.0, 1e-9);
    EXPECT_LT((d[0].centre_distorted - s.camera.DistortPixel(s.truth_undistorted)).norm(), 0.06);
    EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kDetected);
  }
}

// Tilted 10 degrees at 0.3 m, a 3 cm marker's ellipse centres miss the centre's image by
// f (r / Z)^2 tan(10 deg) = 1.7 px; the projective centre does not.
TEST(MarkerDetectorTest, PerspectiveCorrectionRemovesTheTiltBias) {
  const AnalyticScene s = RenderMarker({318.4, 244.9}, 10.0);
  MarkerDetectorOptions mean_of_centres;
  mean_of_centres.perspective_correction = false;
  const MarkerDetectorOptions corrected;
  const std::vector<MarkerDetection> biased =
      DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {s.marker}, mean_of_centres);
  const std::vector<MarkerDetection> exact =
      DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {s.marker}, corrected);
  ASSERT_EQ(biased.size(), 1u);
  ASSERT_EQ(exact.size(), 1u);
  const double bias = (biased[0].centre_undistorted - s.truth_undistorted).norm();
  const double error = (exact[0].centre_undistorted - s.truth_undistorted).norm();
  std::printf(
      "  tilted 10 deg: mean of ellipse centres off by %.3f px, projective centre %.3f px"
      " (spread of ellipse centres %.2f px)\n",
      bias, error, biased[0].centre_spread_px);
  EXPECT_GT(bias, 1.0);
  EXPECT_LT(error, 0.1);
}

TEST(MarkerDetectorTest, AMarkerCutByTheFrameBorderIsNotReported) {
  // The outer disc crosses the left border, the ring does not: the candidate is found and
  // refused. Then the border through the centre.
  for (double x : {90.0, 0.0}) {
    const AnalyticScene s = RenderMarker({x, 240.0}, 0.0);
    std::vector<MarkerAttempt> attempts;
    const std::vector<MarkerDetection> d =
        DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {s.marker},
                      MarkerDetectorOptions{}, &attempts);
    EXPECT_TRUE(d.empty()) << "centre at x = " << x;
    ASSERT_EQ(attempts.size(), 1u);
    if (x > 0) {
      EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kCutByBorder)
          << MarkerOutcomeName(attempts[0].outcome);
    } else {
      EXPECT_TRUE(attempts[0].outcome == MarkerOutcome::kCutByBorder ||
                  attempts[0].outcome == MarkerOutcome::kNotFound)
          << MarkerOutcomeName(attempts[0].outcome);
    }
  }
}

TEST(MarkerDetectorTest, WrongSizeOrFarPredictionsAreRefused) {
  const AnalyticScene s = RenderMarker({320.3, 240.6}, 0.0);
  // The survey says 4 cm, the print is 6 cm: 50% too large for the default tolerance.
  Marker small = s.marker;
  small.diameter_m = 0.04;
  std::vector<MarkerAttempt> attempts;
  EXPECT_TRUE(DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {small},
                            MarkerDetectorOptions{}, &attempts)
                  .empty());
  EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kNotFound);
  // A pose 0.13 m off (433 px, so the prediction is outside the frame) with a 300 px search
  // radius, and then with the default 600 px.
  MarkerDetectorOptions narrow;
  narrow.search_radius_px = 300;
  Pose shifted = s.world_from_camera;
  shifted.position.x() = 0.13;
  EXPECT_TRUE(
      DetectMarkers(s.image.view(), s.camera, shifted, {s.marker}, narrow, &attempts).empty());
  EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kNotFound);
  // ... found with the default radius, centre as accurate as with the exact pose.
  const std::vector<MarkerDetection> d =
      DetectMarkers(s.image.view(), s.camera, shifted, {s.marker}, MarkerDetectorOptions{});
  ASSERT_EQ(d.size(), 1u);
  EXPECT_LT((d[0].centre_undistorted - s.truth_undistorted).norm(), 0.05);
  EXPECT_LT(d[0].predicted_distorted.x(), 0);
  // Behind the camera, and far outside the frame.
  Marker behind = s.marker;
  behind.position.z() = -0.3;
  Marker far = s.marker;
  far.position.x() = 3.0;
  EXPECT_TRUE(DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {behind, far},
                            MarkerDetectorOptions{}, &attempts)
                  .empty());
  EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kBehindCamera);
  EXPECT_EQ(attempts[1].outcome, MarkerOutcome::kOutsideFrame);
}

TEST(MarkerDetectorTest, OptionsAreChecked) {
  EXPECT_TRUE(MarkerDetectorOptions{}.Check().ok());
  MarkerDetectorOptions o;
  o.dot_ratio = 0.7;
  EXPECT_FALSE(o.Check().ok());
  EXPECT_NE(o.Check().message().find("dot_ratio"), std::string::npos);
  o = MarkerDetectorOptions{};
  o.search_radius_px = 0;
  EXPECT_FALSE(o.Check().ok());
  o = MarkerDetectorOptions{};
  o.ambiguity_ratio = 1.5;
  EXPECT_FALSE(o.Check().ok());
  const AnalyticScene s = RenderMarker({320.3, 240.6}, 0.0);
  EXPECT_THROW(DetectMarkers(s.image.view(), s.camera, s.world_from_camera, {s.marker}, o),
               StatusError);
  Camera wrong = s.camera;
  wrong.width = 800;
  EXPECT_THROW(DetectMarkers(s.image.view(), wrong, s.world_from_camera, {s.marker},
                             MarkerDetectorOptions{}),
               StatusError);
}

// ---------------------------------------------------------------------------------------------
// The synthetic survey

struct MarkerInImage {
  int marker = 0;               // index into Survey::markers
  Eigen::Vector2d undistorted;  // the truth
  Eigen::Vector2d distorted;
  double radius_px = 0;      // outer radius, undistorted pixels
  bool well_inside = false;  // the whole disc, with a margin, in the frame
  bool cut = false;          // partly in the frame, partly out
};

class SynthMarkerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::path(::testing::TempDir()) /
                                     "soffit_marker_detector_test");
    std::filesystem::remove_all(*dir_);
    // 6 cm markers (the real targets' size, 120 px) on a 0.2 m grid, so that the tiny preset's
    // 0.32 x 0.24 m frames hold one or two each and some straddle a border. JPEG at quality 92,
    // blur, vignetting and sensor noise as the preset has them.
    const auto r = soffit::testing::RunSoffit(
        "--quiet synth --preset tiny --frames 4 --threads 2 --marker-diameter-m 0.06 "
        "--marker-spacing-m 0.2 -o " +
        dir_->string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
  }

  void SetUp() override {
    Result<Survey> s = LoadSurvey(*dir_ / "survey.json");
    ASSERT_TRUE(s.ok()) << s.status().message();
    survey_ = std::move(s).value();
    Result<SynthTruth> t = LoadSynthTruth(*dir_);
    ASSERT_TRUE(t.ok()) << t.status().message();
    truth_ = std::move(t).value();
    ASSERT_EQ(truth_.images.size(), survey_.images.size());
    Result<std::string> text = ReadSmallFile(*dir_ / "truth" / "markers.json");
    ASSERT_TRUE(text.ok()) << text.status().message();
    std::map<std::string, std::pair<Eigen::Vector2d, double>> canvas_of;  // centre, radius
    const nlohmann::json markers = nlohmann::json::parse(*text);
    for (const auto& m : markers["markers"]) {
      canvas_of[m["id"].get<std::string>()] = {
          Eigen::Vector2d(m["canvas"][0].get<double>(), m["canvas"][1].get<double>()),
          0.5 * m["diameter_px"].get<double>()};
    }
    ASSERT_EQ(canvas_of.size(), survey_.markers.size());
    in_image_.resize(survey_.images.size());
    for (size_t i = 0; i < survey_.images.size(); ++i) {
      const Camera& camera = survey_.cameras[survey_.images[i].camera];
      const Eigen::Matrix3d image_from_canvas = truth_.images[i].canvas_from_image.inverse();
      for (size_t m = 0; m < survey_.markers.size(); ++m) {
        ASSERT_TRUE(canvas_of.count(survey_.markers[m].id)) << survey_.markers[m].id;
        const auto& [canvas, canvas_radius] = canvas_of.at(survey_.markers[m].id);
        MarkerInImage t;
        t.marker = static_cast<int>(m);
        t.undistorted = ApplyHomography(image_from_canvas, canvas);
        t.distorted = camera.DistortPixel(t.undistorted);
        t.radius_px =
            (ApplyHomography(image_from_canvas, canvas + Eigen::Vector2d(canvas_radius, 0)) -
             t.undistorted)
                .norm();
        // Measured in recorded pixels, where the frame border is; the lens shrinks the marker
        // towards the corners, so the undistorted radius is an upper bound.
        const double x = t.distorted.x(), y = t.distorted.y(), r = t.radius_px;
        const double w = camera.width - 1, h = camera.height - 1;
        const double inside_margin = 1.1 * r + 8;
        t.well_inside = x > inside_margin && y > inside_margin && x < w - inside_margin &&
                        y < h - inside_margin;
        const bool any_in = x > -r && y > -r && x < w + r && y < h + r;
        const bool all_in = x > r && y > r && x < w - r && y < h - r;
        t.cut = any_in && !all_in;
        if (t.well_inside || t.cut) in_image_[i].push_back(t);
      }
    }
  }

  GrayImage Load(int i) const {
    Result<GrayImage> g = GrayImage::Read(survey_.images[i].file);
    EXPECT_TRUE(g.ok()) << g.status().message();
    return g.ok() ? std::move(g).value() : GrayImage();
  }
  const Camera& CameraOf(int i) const { return survey_.cameras[survey_.images[i].camera]; }
  Pose TruePose(int i) const { return truth_.images[i].world_from_camera; }
  Pose RoughPose(int i) const {
    return survey_.images[i].rough_pose->world_from_rig * CameraOf(i).rig_from_camera;
  }

  struct Tally {
    int expected = 0;  // markers well inside a frame
    int found = 0;     // of those, detected
    int detections = 0;
    double sum_sq = 0;
    double max_error = 0;
    double seconds = 0;
    int images = 0;
  };

  // Detects in every image with `pose_of` and checks each detection against the truth.
  template <typename PoseOf>
  Tally DetectAll(PoseOf pose_of, const char* label,
                  const MarkerDetectorOptions& options = MarkerDetectorOptions{}) const {
    Tally t;
    for (size_t i = 0; i < survey_.images.size(); ++i) {
      const GrayImage image = Load(static_cast<int>(i));
      const auto start = std::chrono::steady_clock::now();
      std::vector<MarkerAttempt> attempts;
      const std::vector<MarkerDetection> found =
          DetectMarkers(image.view(), CameraOf(static_cast<int>(i)), pose_of(static_cast<int>(i)),
                        survey_.markers, options, &attempts);
      t.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      ++t.images;
      for (const MarkerDetection& d : found) {
        ++t.detections;
        const auto truth =
            std::find_if(in_image_[i].begin(), in_image_[i].end(),
                         [&](const MarkerInImage& m) { return m.marker == d.marker; });
        if (truth == in_image_[i].end()) {
          ADD_FAILURE() << label << ": " << survey_.images[i].path << " reports marker "
                        << survey_.markers[d.marker].id << ", which it does not show";
          continue;
        }
        EXPECT_FALSE(truth->cut) << label << ": " << survey_.images[i].path << " reports "
                                 << survey_.markers[d.marker].id << ", cut by the border";
        const double error = (d.centre_undistorted - truth->undistorted).norm();
        EXPECT_LT(error, 2.0) << label << ": " << survey_.images[i].path << " "
                              << survey_.markers[d.marker].id;
        if (truth->well_inside) {
          ++t.found;
          t.sum_sq += error * error;
          t.max_error = std::max(t.max_error, error);
        }
        std::printf(
            "  %s %s %s: error %.3f px, radius %.1f px, residual %.3f px, spread "
            "%.3f px, %.0f px from the prediction\n",
            label, survey_.images[i].path.c_str(), survey_.markers[d.marker].id.c_str(), error,
            d.radius_px, d.ellipse_residual_px, d.centre_spread_px,
            (d.predicted_distorted - d.centre_distorted).norm());
      }
      for (const MarkerInImage& m : in_image_[i]) {
        if (!m.well_inside) continue;
        ++t.expected;
        EXPECT_TRUE(std::any_of(found.begin(), found.end(),
                                [&](const MarkerDetection& d) { return d.marker == m.marker; }))
            << label << ": " << survey_.images[i].path << " misses " << survey_.markers[m.marker].id
            << " at (" << m.distorted.x() << ", " << m.distorted.y()
            << "): " << MarkerOutcomeName(attempts[m.marker].outcome);
      }
    }
    const double rms = t.found > 0 ? std::sqrt(t.sum_sq / t.found) : 0;
    std::printf(
        "%s poses: %d of %d markers well inside a frame found, %d detections; centre "
        "error RMS %.3f px, max %.3f px; %.1f ms per image\n",
        label, t.found, t.expected, t.detections, rms, t.max_error, 1e3 * t.seconds / t.images);
    return t;
  }

  static std::filesystem::path* dir_;
  Survey survey_;
  SynthTruth truth_;
  std::vector<std::vector<MarkerInImage>> in_image_;  // per image: markers wholly or partly in it
};
std::filesystem::path* SynthMarkerTest::dir_ = nullptr;

TEST_F(SynthMarkerTest, TheSurveyShowsMarkersWholeAndCut) {
  // Guards the test data: the other tests mean little without these.
  int whole = 0, cut = 0, empty = 0;
  for (const auto& list : in_image_) {
    for (const MarkerInImage& m : list) {
      whole += m.well_inside;
      cut += m.cut;
    }
    empty += list.empty();
  }
  std::printf("%zu frames: %d markers well inside one, %d cut by a border, %d frames without\n",
              in_image_.size(), whole, cut, empty);
  EXPECT_GE(whole, 8);
  EXPECT_GE(cut, 3);
  EXPECT_GE(empty, 2);
}

TEST_F(SynthMarkerTest, TruePosesFindEveryMarkerToAFractionOfAPixel) {
  const Tally t = DetectAll([this](int i) { return TruePose(i); }, "true");
  EXPECT_EQ(t.found, t.expected);
  ASSERT_GT(t.found, 0);
  EXPECT_LE(std::sqrt(t.sum_sq / t.found), 0.3);
}

TEST_F(SynthMarkerTest, RoughPosesFindThemAsAccurately) {
  const Tally t = DetectAll([this](int i) { return RoughPose(i); }, "rough");
  EXPECT_EQ(t.found, t.expected);
  ASSERT_GT(t.found, 0);
  EXPECT_LE(std::sqrt(t.sum_sq / t.found), 0.3);
}

// The weighted mean of the ellipse centres instead of the projective centre: biased by the
// tilt, but near fronto-parallel still well within the bound (the report shows by how much the
// projective centre does better at this close range).
TEST_F(SynthMarkerTest, MeanOfEllipseCentresAlsoMeetsTheBoundNearFrontoParallel) {
  MarkerDetectorOptions mean_of_centres;
  mean_of_centres.perspective_correction = false;
  const Tally t =
      DetectAll([this](int i) { return TruePose(i); }, "true, mean of centres", mean_of_centres);
  EXPECT_EQ(t.found, t.expected);
  ASSERT_GT(t.found, 0);
  EXPECT_LE(std::sqrt(t.sum_sq / t.found), 0.3);
}

// Frames that show no marker: nothing with the survey's markers, and nothing when told that a
// marker sits anywhere on a 3 x 3 grid over the frame (the window then covers the whole frame
// of concrete, cracks, pores and bevels).
TEST_F(SynthMarkerTest, FramesWithoutMarkersGiveNoDetections) {
  int frames = 0;
  for (size_t i = 0; i < survey_.images.size(); ++i) {
    if (!in_image_[i].empty()) continue;
    ++frames;
    const int index = static_cast<int>(i);
    const GrayImage image = Load(index);
    const Camera& camera = CameraOf(index);
    EXPECT_TRUE(DetectMarkers(image.view(), camera, RoughPose(index), survey_.markers,
                              MarkerDetectorOptions{})
                    .empty())
        << survey_.images[i].path;
    std::vector<Marker> phantoms;
    for (int gx = 1; gx <= 3; ++gx) {
      for (int gy = 1; gy <= 3; ++gy) {
        Eigen::Vector3d p;
        ASSERT_TRUE(IntersectPlane(camera, TruePose(index), survey_.planes[0],
                                   {gx * camera.width / 4.0, gy * camera.height / 4.0}, &p));
        phantoms.push_back(Marker{"phantom", p, 0.06});
      }
    }
    std::vector<MarkerAttempt> attempts;
    EXPECT_TRUE(DetectMarkers(image.view(), camera, TruePose(index), phantoms,
                              MarkerDetectorOptions{}, &attempts)
                    .empty())
        << survey_.images[i].path;
    for (const MarkerAttempt& a : attempts) {
      EXPECT_EQ(a.outcome, MarkerOutcome::kNotFound) << survey_.images[i].path;
      EXPECT_EQ(a.candidates, 0);
    }
  }
  EXPECT_GE(frames, 2);
}

// The same frame cropped so that its right border runs through a marker: through the black
// disc only (the ring whole: a candidate, refused as cut), then through the centre.
TEST_F(SynthMarkerTest, AMarkerHalfOutsideTheFrameIsNotReported) {
  int tried = 0;
  for (size_t i = 0; i < survey_.images.size() && tried < 3; ++i) {
    for (const MarkerInImage& m : in_image_[i]) {
      if (!m.well_inside || truth_.images[i].blur_px > 0) continue;
      ++tried;
      const int index = static_cast<int>(i);
      const GrayImage image = Load(index);
      for (double fraction : {0.8, 0.0}) {
        Camera cropped = CameraOf(index);
        cropped.width = static_cast<int>(std::lround(m.distorted.x() + fraction * m.radius_px));
        GrayImageView view = image.view();
        view.width = cropped.width;  // same rows, same stride: the left part of the frame
        std::vector<MarkerAttempt> attempts;
        const std::vector<MarkerDetection> found =
            DetectMarkers(view, cropped, TruePose(index), {survey_.markers[m.marker]},
                          MarkerDetectorOptions{}, &attempts);
        EXPECT_TRUE(found.empty()) << survey_.images[i].path << " cropped at " << cropped.width;
        if (fraction > 0) {
          EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kCutByBorder)
              << survey_.images[i].path << ": " << MarkerOutcomeName(attempts[0].outcome);
        }
      }
      break;
    }
  }
  EXPECT_GE(tried, 2);
}

// A pose error longer than half the distance between two markers of a frame: B's prediction
// lands nearer A's target than its own, so nearest-prediction matching would swap them. The
// common shift of both identifies them.
TEST_F(SynthMarkerTest, APoseErrorBeyondHalfTheMarkerSpacingStillIdentifiesThem) {
  bool tried = false;
  for (size_t i = 0; i < survey_.images.size() && !tried; ++i) {
    std::vector<const MarkerInImage*> whole;
    for (const MarkerInImage& m : in_image_[i]) {
      if (m.well_inside) whole.push_back(&m);
    }
    if (whole.size() < 2) continue;
    tried = true;
    const int index = static_cast<int>(i);
    const MarkerInImage& a = *whole[0];
    const MarkerInImage& b = *whole[1];
    Pose wrong = TruePose(index);
    wrong.position +=
        0.6 * (survey_.markers[b.marker].position - survey_.markers[a.marker].position);
    const GrayImage image = Load(index);
    std::vector<MarkerAttempt> attempts;
    const std::vector<MarkerDetection> found = DetectMarkers(
        image.view(), CameraOf(index), wrong, survey_.markers, MarkerDetectorOptions{}, &attempts);
    // The premise: B's prediction is nearer A's target.
    const Eigen::Vector2d predicted_b = attempts[b.marker].predicted_distorted;
    ASSERT_LT((predicted_b - a.distorted).norm(), (predicted_b - b.distorted).norm());
    for (const MarkerInImage* m : {&a, &b}) {
      const auto d = std::find_if(found.begin(), found.end(),
                                  [&](const MarkerDetection& x) { return x.marker == m->marker; });
      ASSERT_NE(d, found.end()) << survey_.images[i].path << " " << survey_.markers[m->marker].id
                                << ": " << MarkerOutcomeName(attempts[m->marker].outcome);
      EXPECT_LT((d->centre_undistorted - m->undistorted).norm(), 0.3)
          << survey_.images[i].path << " " << survey_.markers[m->marker].id;
    }
  }
  EXPECT_TRUE(tried);
}

// Told of one marker halfway between two that a frame shows, the detector finds both at about
// the same distance and reports neither.
TEST_F(SynthMarkerTest, TwoCandidatesAtSimilarDistancesAreAmbiguous) {
  bool tried = false;
  for (size_t i = 0; i < survey_.images.size() && !tried; ++i) {
    std::vector<const MarkerInImage*> whole;
    for (const MarkerInImage& m : in_image_[i]) {
      if (m.well_inside) whole.push_back(&m);
    }
    if (whole.size() < 2) continue;
    tried = true;
    const int index = static_cast<int>(i);
    const GrayImage image = Load(index);
    const Marker between{"between",
                         0.5 * (survey_.markers[whole[0]->marker].position +
                                survey_.markers[whole[1]->marker].position),
                         0.06};
    std::vector<MarkerAttempt> attempts;
    EXPECT_TRUE(DetectMarkers(image.view(), CameraOf(index), TruePose(index), {between},
                              MarkerDetectorOptions{}, &attempts)
                    .empty());
    EXPECT_EQ(attempts[0].outcome, MarkerOutcome::kAmbiguous)
        << MarkerOutcomeName(attempts[0].outcome);
    EXPECT_EQ(attempts[0].candidates, 2);
  }
  EXPECT_TRUE(tried);
}

}  // namespace
}  // namespace soffit
