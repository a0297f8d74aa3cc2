// Matching on the synthetic survey (`soffit synth --preset tiny`): neighbouring frames of a
// strip and the rig's two cameras, against the truth's canvas_from_image homographies.
//
// The truth maps *undistorted* pixels and the tiny preset's lenses have k1 ~ -0.08 (about 20
// pixels at the frame corners), so the images are undistorted with their cameras first, as
// the pipeline does before matching; the homography between undistorted frames of a plane
// is then exact and the bound is the same 0.3 px as for the analytic pairs.
// The tiny frames are 640x480 of bland concrete: at their coarsest level (160x120) SIFT
// finds too little, so each pair is seeded with the homography the rough poses predict,
// exactly as the alignment stage will call the matcher.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "engine/match/gray_image.h"
#include "engine/match/pair_matcher.h"
#include "io/atomic_file.h"
#include "io/canvas.h"
#include "io/survey_json.h"
#include "tests/engine/match/concrete_texture.h"
#include "tests/support/cli.h"

namespace soffit {
namespace {

using testing::RmsOverOverlap;

// The undistorted image a distortion-free camera would record: each pixel samples the
// recorded image where the lens put it (bilinear; clamped at the frame's edge).
GrayImage Undistort(const GrayImage& recorded, const Camera& camera) {
  GrayImage out(recorded.width(), recorded.height());
  const int w = recorded.width(), h = recorded.height();
  for (int y = 0; y < h; ++y) {
    uint8_t* row = out.mutable_row(y);
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector2d d = camera.DistortPixel(Eigen::Vector2d(x, y));
      const double sx = std::clamp(d.x(), 0.0, w - 1.001), sy = std::clamp(d.y(), 0.0, h - 1.001);
      const int x0 = static_cast<int>(sx), y0 = static_cast<int>(sy);
      const double fx = sx - x0, fy = sy - y0;
      const uint8_t* r0 = recorded.data() + static_cast<size_t>(y0) * w + x0;
      const uint8_t* r1 = r0 + w;
      const double v =
          (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
      row[x] = static_cast<uint8_t>(std::lround(v));
    }
  }
  return out;
}

class SynthSurveyMatchTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::path(::testing::TempDir()) /
                                     "soffit_synth_survey_match_test");
    std::filesystem::remove_all(*dir_);
    const auto r = soffit::testing::RunSoffit("--quiet synth --preset tiny -o " + dir_->string());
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
    Result<std::string> text = ReadSmallFile(*dir_ / "truth" / "images.json");
    ASSERT_TRUE(text.ok()) << text.status().message();
    const nlohmann::json index = nlohmann::json::parse(*text);
    for (const auto& image : index["images"]) {
      Eigen::Matrix3d h;
      for (int i = 0; i < 9; ++i) h(i / 3, i % 3) = image["canvas_from_image"][i].get<double>();
      truth_[image["path"].get<std::string>()] = h;
    }
  }

  int Index(const std::string& path) const {
    for (size_t i = 0; i < survey_.images.size(); ++i) {
      if (survey_.images[i].path == path) return static_cast<int>(i);
    }
    ADD_FAILURE() << path << " is not in the survey";
    return 0;
  }
  GrayImage Load(int i) const {
    const SurveyImage& image = survey_.images[i];
    Result<GrayImage> g = GrayImage::Read(image.file);
    EXPECT_TRUE(g.ok()) << g.status().message();
    return Undistort(*g, survey_.cameras[image.camera]);
  }
  Eigen::Matrix3d RoughCanvasFromImage(int i) const {
    const SurveyImage& image = survey_.images[i];
    const Camera& camera = survey_.cameras[image.camera];
    return CanvasFromImage(camera, image.rough_pose->world_from_rig,
                           CanvasGeometry::ForSurvey(survey_));
  }

  // Matches B onto A and returns the RMS error over the overlap against the truth.
  double MatchAgainstTruth(const std::string& path_a, const std::string& path_b,
                           PairMatch* match) const {
    const int a = Index(path_a), b = Index(path_b);
    const GrayImage image_a = Load(a), image_b = Load(b);
    const Eigen::Matrix3d truth = truth_.at(path_a).inverse() * truth_.at(path_b);
    const Eigen::Matrix3d predicted = RoughCanvasFromImage(a).inverse() * RoughCanvasFromImage(b);
    *match = PairMatcher(MatchOptions{}).Match(image_a.view(), image_b.view(), predicted);
    const double predicted_rms =
        RmsOverOverlap(predicted / predicted(2, 2), truth / truth(2, 2), image_b.width(),
                       image_b.height(), image_a.width(), image_a.height());
    const double rms = RmsOverOverlap(match->a_from_b, truth / truth(2, 2), image_b.width(),
                                      image_b.height(), image_a.width(), image_a.height());
    std::printf("  %s <- %s: %s, seed %s, %d inliers of %d, rms %.3f px (rough poses %.1f px)\n",
                path_a.c_str(), path_b.c_str(), match->ok ? "ok" : match->failure.c_str(),
                MatchSeedName(match->seed), match->inliers, match->tentative, rms, predicted_rms);
    return rms;
  }

  static std::filesystem::path* dir_;
  Survey survey_;
  std::map<std::string, Eigen::Matrix3d> truth_;
};
std::filesystem::path* SynthSurveyMatchTest::dir_ = nullptr;

TEST_F(SynthSurveyMatchTest, ConsecutiveFramesOfAStrip) {
  for (const auto& [a, b] : std::vector<std::pair<std::string, std::string>>{
           {"images/s00_f000_c0.jpg", "images/s00_f001_c0.jpg"},
           {"images/s00_f001_c1.jpg", "images/s00_f002_c1.jpg"},
           {"images/s01_f000_c0.jpg", "images/s01_f001_c0.jpg"}}) {
    PairMatch m;
    const double rms = MatchAgainstTruth(a, b, &m);
    ASSERT_TRUE(m.ok) << a << " <- " << b << ": " << m.failure;
    EXPECT_LT(rms, 0.3) << a << " <- " << b;
    EXPECT_GE(m.inliers, 50);
  }
}

TEST_F(SynthSurveyMatchTest, TheRigsTwoCameras) {
  PairMatch m;
  const double rms = MatchAgainstTruth("images/s00_f001_c0.jpg", "images/s00_f001_c1.jpg", &m);
  ASSERT_TRUE(m.ok) << m.failure;
  EXPECT_LT(rms, 0.3);
}

}  // namespace
}  // namespace soffit
