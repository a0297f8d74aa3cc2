// Structure-line observations on the synthetic survey's bevels (`soffit synth --preset tiny
// --bevels 2`): two chamfers along the span, each with two edges 25 mm (50 px) apart, listed
// in survey.json as four structure lines. Samples are judged against the true line: the 3D
// segment projected with the TRUE pose into undistorted pixels.
#include "engine/align/line_observer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/synth/footprint.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using ::testing::StartsWith;

class LineObserverTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) / "soffit_line_observer_test");
    fs::remove_all(*dir_);
    const auto r =
        soffit::testing::RunSoffit("--quiet synth --preset tiny --bevels 2 -o " + dir_->string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    Result<Survey> s = LoadSurvey(*dir_ / "survey.json");
    ASSERT_TRUE(s.ok()) << s.status().message();
    survey_ = new Survey(std::move(s).value());
    Result<SynthTruth> t = LoadSynthTruth(*dir_);
    ASSERT_TRUE(t.ok()) << t.status().message();
    truth_ = new SynthTruth(std::move(t).value());
    ASSERT_EQ(survey_->lines.size(), 4u);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete survey_;
    delete truth_;
  }
  void SetUp() override { ASSERT_NE(truth_, nullptr) << "the suite's set-up failed"; }

  static const Camera& CameraOf(int i) { return survey_->cameras[survey_->images[i].camera]; }
  static const Pose& TruePose(int i) { return truth_->images[i].world_from_camera; }
  static GrayImage Load(int i) {
    Result<GrayImage> g = GrayImage::Read(survey_->images[i].file);
    EXPECT_TRUE(g.ok()) << g.status().message();
    return g.ok() ? std::move(g).value() : GrayImage();
  }

  // The true line in undistorted pixels, as (a, b, c) with a^2 + b^2 = 1.
  static Eigen::Vector3d TrueLine(int i, int l) {
    const Pose camera_from_world = TruePose(i).Inverse();
    const Camera& c = CameraOf(i);
    auto project = [&](const Eigen::Vector3d& w) {
      const Eigen::Vector3d p = camera_from_world.Apply(w);
      return Eigen::Vector2d(c.fx * p.x() / p.z() + c.cx, c.fy * p.y() / p.z() + c.cy);
    };
    const Eigen::Vector2d a = project(survey_->lines[l].from), b = project(survey_->lines[l].to);
    const Eigen::Vector2d n = Eigen::Vector2d(-(b - a).y(), (b - a).x()).normalized();
    return {n.x(), n.y(), -n.dot(a)};
  }

  // How many pixels of `line` the true frame of image i sees at least `inset_px` inside its
  // border (1 mm steps along the line, at 0.5 mm per pixel).
  static double VisibleLengthPx(int i, const StructureLine& line, double inset_px = 0) {
    const Camera& camera = CameraOf(i);
    const Pose camera_from_world = TruePose(i).Inverse();
    const double length_m = (line.to - line.from).norm();
    const int steps = static_cast<int>(length_m / 0.001);
    int seen = 0;
    for (int k = 0; k <= steps; ++k) {
      const Eigen::Vector3d p = line.from + (line.to - line.from) * (k / double(steps));
      if (!FrameSees(camera, TruePose(i), p)) continue;
      const Eigen::Vector2d px = camera.Project(camera_from_world.Apply(p));
      if (px.x() >= inset_px && px.y() >= inset_px && px.x() <= camera.width - 1 - inset_px &&
          px.y() <= camera.height - 1 - inset_px) {
        ++seen;
      }
    }
    return seen * 0.001 / (survey_->output.gsd_mm * 1e-3);
  }
  static double VisibleLengthPx(int i, int l, double inset_px = 0) {
    return VisibleLengthPx(i, survey_->lines[l], inset_px);
  }

  struct Errors {
    double sum_sq = 0;
    int samples = 0;
    int lines = 0;
    double worst_line_rms = 0;
    double sum_abs_shift = 0;  // the common shift the observer found, summed over lines
    double mean_abs_shift() const { return lines > 0 ? sum_abs_shift / lines : 0; }
    double rms() const { return samples > 0 ? std::sqrt(sum_sq / samples) : 0; }
  };

  // Observes every image with the pose `pose_of(i)` and measures the samples against the
  // true lines. A line seen over at least 300 px, 10 px or more inside the frame, must be
  // observed; one the frame does not see at all must not.
  template <typename PoseOf>
  static Errors ObserveAll(PoseOf pose_of, const char* label) {
    Errors all;
    for (int i = 0; i < static_cast<int>(survey_->images.size()); ++i) {
      const GrayImage image = Load(i);
      const std::vector<LineObservation> obs = ObserveLines(image.view(), CameraOf(i), pose_of(i),
                                                            survey_->lines, LineObserverOptions{});
      std::map<int, const LineObservation*> by_line;
      for (const auto& o : obs) by_line[o.line] = &o;
      for (int l = 0; l < static_cast<int>(survey_->lines.size()); ++l) {
        const double visible = VisibleLengthPx(i, l);
        if (!by_line.count(l)) {
          const double inside = VisibleLengthPx(i, l, 10);
          EXPECT_LT(inside, 300) << label << ": " << survey_->images[i].path << " sees "
                                 << survey_->lines[l].id << " over " << inside
                                 << " px but gave no observation";
          continue;
        }
        const LineObservation& o = *by_line[l];
        EXPECT_GT(visible, 0) << label << ": " << survey_->images[i].path << " observed "
                              << survey_->lines[l].id << ", which it does not see";
        const Eigen::Vector3d truth = TrueLine(i, l);
        double sum_sq = 0;
        for (const auto& p : o.samples) {
          const double r = truth.x() * p.x() + truth.y() * p.y() + truth.z();
          sum_sq += r * r;
        }
        const double rms = std::sqrt(sum_sq / o.samples.size());
        std::printf(
            "  %s: %s %s: %zu of %d samples, rms %.3f px from the true line, fit %.3f px, "
            "shift %.1f px\n",
            label, survey_->images[i].path.c_str(), survey_->lines[l].id.c_str(), o.samples.size(),
            o.in_frame, rms, o.rms_px, o.offset_px);
        all.sum_sq += sum_sq;
        all.samples += static_cast<int>(o.samples.size());
        all.lines += 1;
        all.worst_line_rms = std::max(all.worst_line_rms, rms);
        all.sum_abs_shift += std::abs(o.offset_px);
        // Consecutive samples are whole multiples of the 20 px spacing apart (gaps where a
        // sample was dropped); refining across the line under lens distortion moves them
        // along it a little, more for samples farther apart.
        for (size_t k = 1; k < o.samples.size(); ++k) {
          const double d = (o.samples[k] - o.samples[k - 1]).norm();
          const double n = std::max(1.0, std::round(d / 20));
          EXPECT_NEAR(d, 20 * n, 0.5 + 0.2 * n) << survey_->images[i].path;
        }
      }
    }
    std::printf("  %s: %d line observations, %d samples, rms %.3f px, worst line %.3f px\n", label,
                all.lines, all.samples, all.rms(), all.worst_line_rms);
    return all;
  }

  static fs::path* dir_;
  static Survey* survey_;
  static SynthTruth* truth_;
};
fs::path* LineObserverTest::dir_ = nullptr;
Survey* LineObserverTest::survey_ = nullptr;
SynthTruth* LineObserverTest::truth_ = nullptr;

TEST_F(LineObserverTest, WithTheTruePoseSamplesLieOnTheTrueLine) {
  const Errors e = ObserveAll([](int i) { return TruePose(i); }, "true pose");
  ASSERT_GE(e.lines, 6) << "the survey should show the bevels in several images";
  EXPECT_LT(e.rms(), 0.3);
  EXPECT_LT(e.worst_line_rms, 0.5);
}

// 1.5 cm across the bevels (world y = plane v) is 30 px: more than half the 50 px between a
// bevel's two edges, so a search that only took the nearest or the strongest edge per line
// would land on the wrong one for one of the two signs.
TEST_F(LineObserverTest, APoseOffByCentimetresAcrossTheLinesStillFindsTheTrueLine) {
  for (const double dy : {0.015, -0.015}) {
    const Errors e = ObserveAll(
        [dy](int i) {
          Pose p = TruePose(i);
          p.position.y() += dy;
          return p;
        },
        dy > 0 ? "pose +1.5 cm" : "pose -1.5 cm");
    ASSERT_GE(e.lines, 6);
    // The prediction really was off by about 30 px, and the samples still sit on the line.
    EXPECT_NEAR(e.mean_abs_shift(), 30, 3) << "shift " << dy;
    EXPECT_LT(e.rms(), 0.5) << "shift " << dy;
    EXPECT_LT(e.worst_line_rms, 1.0) << "shift " << dy;
  }
}

TEST_F(LineObserverTest, AnImageThatSeesNoLineGivesNoObservation) {
  int checked = 0;
  for (int i = 0; i < static_cast<int>(survey_->images.size()); ++i) {
    double visible = 0;
    for (int l = 0; l < static_cast<int>(survey_->lines.size()); ++l) {
      visible += VisibleLengthPx(i, l);
    }
    if (visible > 0) continue;
    const GrayImage image = Load(i);
    EXPECT_THAT(
        ObserveLines(image.view(), CameraOf(i), TruePose(i), survey_->lines, LineObserverOptions{}),
        ::testing::IsEmpty())
        << survey_->images[i].path;
    ++checked;
  }
  std::printf("  %d images see no line\n", checked);
  EXPECT_GT(checked, 0) << "the survey should have an image that sees no line";

  // Lines a metre away from every frame, and a line behind the camera.
  std::vector<StructureLine> away = survey_->lines;
  for (auto& l : away) {
    l.from.y() += 1.0;
    l.to.y() += 1.0;
  }
  StructureLine behind;
  behind.from = TruePose(0).Apply(Eigen::Vector3d(-0.1, 0, -0.05));
  behind.to = TruePose(0).Apply(Eigen::Vector3d(0.1, 0, -0.05));
  away.push_back(behind);
  const GrayImage image = Load(0);
  EXPECT_THAT(ObserveLines(image.view(), CameraOf(0), TruePose(0), away, LineObserverOptions{}),
              ::testing::IsEmpty());
}

TEST_F(LineObserverTest, AttitudeErrorsOfHalfADegreeStillFindTheTrueLine) {
  // Yaw turns the lines in the image (about 2.8 px over a 640 px frame), pitch and roll shift
  // them (about 4.5 px at 0.26 m): what the common shift and the refine window must absorb.
  for (const Eigen::Vector3d& rpy : {Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d(0.5, 0.5, -0.5)}) {
    const Errors e = ObserveAll(
        [&rpy](int i) {
          Pose p = TruePose(i);
          p.rotation = p.rotation * RotationFromRpyDeg(rpy);
          return p;
        },
        "attitude");
    ASSERT_GE(e.lines, 6);
    EXPECT_LT(e.rms(), 0.5) << rpy.transpose();
  }
}

TEST_F(LineObserverTest, ALineWhereTheConcreteHasNoEdgeIsNotObserved) {
  // Between the two bevels and halfway between two formwork board joints (which are faint
  // edges themselves): texture and noise must not be taken for an edge.
  const double board = truth_->params.board_width_m;
  const double v_min = truth_->canvas.plane.v_min;
  const double lo = survey_->lines[1].from.y(), hi = survey_->lines[2].from.y();
  const double mid_board = v_min + (std::floor(((lo + hi) / 2 - v_min) / board) + 0.5) * board;
  ASSERT_GT(std::min(mid_board - lo, hi - mid_board), 0.03) << "no blank strip between bevels";
  StructureLine blank = survey_->lines[0];
  blank.from.y() = blank.to.y() = mid_board;
  int tried = 0;
  for (int i = 0; i < static_cast<int>(survey_->images.size()); ++i) {
    if (VisibleLengthPx(i, blank) < 300) continue;
    const GrayImage image = Load(i);
    for (const LineObservation& o :
         ObserveLines(image.view(), CameraOf(i), TruePose(i), {blank}, LineObserverOptions{})) {
      ADD_FAILURE() << survey_->images[i].path << ": an edge " << o.offset_px
                    << " px from a line on blank concrete (" << o.samples.size() << " samples, rms "
                    << o.rms_px << ")";
    }
    ++tried;
  }
  std::printf("  %d images see the blank line\n", tried);
  EXPECT_GT(tried, 0);
}

TEST(LineObserverOptionsTest, CheckNamesTheBadField) {
  EXPECT_TRUE(LineObserverOptions{}.Check().ok());
  LineObserverOptions o;
  o.refine_radius_px = 50;
  EXPECT_THAT(o.Check().message(), StartsWith("LineObserverOptions.refine_radius_px"));
  o = {};
  o.min_inlier_fraction = 1.5;
  EXPECT_THAT(o.Check().message(), StartsWith("LineObserverOptions.min_inlier_fraction"));
  o = {};
  o.spacing_px = 0;
  EXPECT_FALSE(o.Check().ok());
  const GrayImage image(64, 48);
  Camera camera;
  camera.width = 64;
  camera.height = 48;
  camera.fx = camera.fy = 50;
  EXPECT_THROW(ObserveLines(image.view(), camera, Pose{}, {}, o), StatusError);
}

}  // namespace
}  // namespace soffit
