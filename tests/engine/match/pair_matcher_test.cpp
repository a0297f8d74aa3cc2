// PairMatcher on images with a known homography: accuracy over the overlap, the seeded path
// for bland concrete, clean failure without overlap, and determinism.
#include "engine/match/pair_matcher.h"

#include <chrono>
#include <cstdio>
#include <optional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "engine/match/feature_extractor.h"
#include "engine/match/homography_fit.h"
#include "tests/engine/match/concrete_texture.h"

namespace soffit {
namespace {

using testing::ConcreteTexture;
using ::testing::HasSubstr;
using testing::MakeAFromB;
using testing::Photometric;
using testing::RenderImage;
using testing::RmsOverOverlap;
using testing::TextureParams;

void PrintLevels(const PairMatch& m) {
  for (const LevelStats& s : m.levels) {
    std::printf("  level %d (x%.0f) %-6s tentative %4d inliers %4d rms %.3f radius %d %s\n",
                s.level, s.scale, s.method == LevelMethod::kSift ? "sift" : "guided", s.tentative,
                s.inliers, s.rms_px, s.search_radius, s.accepted ? "accepted" : "rejected");
  }
}

struct Pair {
  GrayImage a, b;
  Eigen::Matrix3d a_from_b;
};

Pair MakePair(const TextureParams& tp, int w, int h, const Eigen::Matrix3d& a_from_b,
              double noise = 2.0, int supersample = 2) {
  const ConcreteTexture texture(tp);
  Pair p;
  p.a_from_b = a_from_b;
  p.a = RenderImage(texture, w, h, Eigen::Matrix3d::Identity(), {1.0, 0.0, noise, 11, supersample});
  p.b = RenderImage(texture, w, h, a_from_b, {0.85, 18.0, noise, 12, supersample});
  return p;
}

TEST(PairMatcher, RecoversAKnownHomographyWithinATenthOfAPixel) {
  const Eigen::Matrix3d truth = MakeAFromB(3.0, 1.03, 430, 40, 2e-6, -3e-6);
  const Pair p = MakePair(TextureParams{}, 1200, 800, truth);
  const PairMatcher matcher{MatchOptions{}};
  const auto t0 = std::chrono::steady_clock::now();
  const PairMatch m = matcher.Match(p.a.view(), p.b.view());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  PrintLevels(m);
  ASSERT_TRUE(m.ok) << m.failure;
  EXPECT_EQ(m.seed, MatchSeed::kSift);
  int samples = 0;
  const double rms = RmsOverOverlap(m.a_from_b, truth, 1200, 800, 1200, 800, 8, &samples);
  std::printf("  rms over overlap %.4f px (%d samples), %d inliers of %d, %.3f s\n", rms, samples,
              m.inliers, m.tentative, seconds);
  EXPECT_LT(rms, 0.1);  // the issue asks for 0.3; noise-free geometry allows far better
  EXPECT_GT(samples, 1000);
  EXPECT_GE(m.inliers, 100);
  EXPECT_EQ(m.inliers, static_cast<int>(m.pairs.size()));
  EXPECT_GT(m.inlier_ratio, 0.5);
  EXPECT_LE(m.inlier_ratio, 1.0);
  ASSERT_EQ(m.levels.size(), 3u);
  EXPECT_EQ(m.levels[0].level, 2);
  EXPECT_EQ(m.levels[2].level, 0);
  // Every returned pair agrees with the truth, not just with the estimate.
  int far = 0;
  for (const PointPair& pp : m.pairs) {
    if (TransferError(truth, pp.point_in_b, pp.point_in_a) > 1.0) ++far;
  }
  EXPECT_LE(far, m.inliers / 100);
}

// Bland concrete: smooth shading and a fine grain only, finer than the coarser levels'
// pixels, so what is left of it there is aliasing that differs between the two images.
TextureParams SparseTexture() {
  TextureParams t;
  t.seed = 21;
  t.shading_amplitude = 12;
  t.detail_octaves = 0;
  t.speckle_density = 0;
  t.low_texture_fraction = 0;
  t.grain_amplitude = 5;
  return t;
}

TEST(PairMatcher, SparseTextureNeedsThePredictedHomography) {
  const Eigen::Matrix3d truth = MakeAFromB(1.0, 1.0, 380, -25);
  // The grain is band-limited below the Nyquist frequency: point sampling does not alias it.
  const Pair p = MakePair(SparseTexture(), 1000, 700, truth, 1.0, 1);
  const PairMatcher matcher{MatchOptions{}};

  const PairMatch alone = matcher.Match(p.a.view(), p.b.view());
  PrintLevels(alone);
  EXPECT_FALSE(alone.ok);
  EXPECT_THAT(alone.failure, HasSubstr("SIFT found"));
  EXPECT_THAT(alone.failure, HasSubstr("no predicted homography"));

  // A prediction from rough poses: 12 px and half a degree off.
  const Eigen::Matrix3d predicted = MakeAFromB(1.5, 1.0, 392, -15);
  const PairMatch seeded = matcher.Match(p.a.view(), p.b.view(), predicted);
  PrintLevels(seeded);
  ASSERT_TRUE(seeded.ok) << seeded.failure;
  EXPECT_EQ(seeded.seed, MatchSeed::kPredicted);
  const double rms = RmsOverOverlap(seeded.a_from_b, truth, 1000, 700, 1000, 700);
  std::printf("  seeded rms %.4f px, %d inliers\n", rms, seeded.inliers);
  EXPECT_LT(rms, 0.3);
}

TEST(PairMatcher, RotationScaleAndPerspectiveAreFollowedByTheWarpedTemplates) {
  // 12 degrees and 10% scale: raw patches would decorrelate at the corners of a 15x15 window.
  const Eigen::Matrix3d truth = MakeAFromB(12.0, 0.9, 360, -60, -1.5e-5, 1e-5);
  const Pair p = MakePair(TextureParams{}, 900, 700, truth);
  const PairMatch m = PairMatcher(MatchOptions{}).Match(p.a.view(), p.b.view());
  PrintLevels(m);
  ASSERT_TRUE(m.ok) << m.failure;
  const double rms = RmsOverOverlap(m.a_from_b, truth, 900, 700, 900, 700);
  std::printf("  rms over overlap %.4f px\n", rms);
  EXPECT_LT(rms, 0.3);
  EXPECT_GT(m.inliers, 200);
}

TEST(PairMatcher, NoOverlapFailsCleanly) {
  const ConcreteTexture texture{TextureParams{}};
  const GrayImage a = RenderImage(texture, 800, 600, Eigen::Matrix3d::Identity(), {});
  const Eigen::Matrix3d far_away = MakeAFromB(0, 1, 5000, 3000);
  const GrayImage b = RenderImage(texture, 800, 600, far_away, {0.9, 5, 1.0, 3});
  const PairMatcher matcher{MatchOptions{}};

  const PairMatch m = matcher.Match(a.view(), b.view());
  EXPECT_FALSE(m.ok);
  EXPECT_FALSE(m.failure.empty());
  EXPECT_EQ(m.inliers, 0);
  EXPECT_TRUE(m.pairs.empty());
  std::printf("  failure: %s\n", m.failure.c_str());

  // A prediction that puts B beside A (as wrong rough poses might) is refuted, not trusted.
  const PairMatch seeded = matcher.Match(a.view(), b.view(), MakeAFromB(0, 1, 500, 0));
  EXPECT_FALSE(seeded.ok);
  EXPECT_THAT(seeded.failure, HasSubstr("predicted seed"));
  std::printf("  failure: %s\n", seeded.failure.c_str());

  // A prediction that puts B nowhere near A says so.
  const PairMatch disjoint = matcher.Match(a.view(), b.view(), MakeAFromB(0, 1, 2000, 0));
  EXPECT_FALSE(disjoint.ok);
  EXPECT_THAT(disjoint.failure, HasSubstr("no overlap"));
}

TEST(PairMatcher, SameResultWhateverTheThreadCount) {
  const Eigen::Matrix3d truth = MakeAFromB(-2.0, 1.0, 260, 30);
  const Pair p = MakePair(TextureParams{}, 640, 480, truth);
  const PairMatcher matcher{MatchOptions{}};
  const PairMatch parallel = matcher.Match(p.a.view(), p.b.view());
  PairMatch serial;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    serial = matcher.Match(p.a.view(), p.b.view());
  }
  ASSERT_TRUE(parallel.ok) << parallel.failure;
  ASSERT_EQ(parallel.pairs.size(), serial.pairs.size());
  EXPECT_EQ(parallel.a_from_b, serial.a_from_b);
  for (size_t i = 0; i < serial.pairs.size(); ++i) {
    EXPECT_EQ(parallel.pairs[i].point_in_a, serial.pairs[i].point_in_a);
    EXPECT_EQ(parallel.pairs[i].point_in_b, serial.pairs[i].point_in_b);
  }
}

TEST(PairMatcher, OptionsAreChecked) {
  EXPECT_TRUE(MatchOptions{}.Check().ok());
  MatchOptions o;
  o.ratio = 1.5;
  EXPECT_THAT(o.Check().message(), HasSubstr("MatchOptions.ratio"));
  o = MatchOptions{};
  o.levels = 2;  // the per-level thresholds still have three entries
  EXPECT_THAT(o.Check().message(), HasSubstr("ransac_threshold_px: needs one entry per level"));
  o.ransac_threshold_px = {1.5, 2.0};
  EXPECT_TRUE(o.Check().ok());
  o.ncc_patch_size = 14;
  EXPECT_THAT(o.Check().message(), HasSubstr("ncc_patch_size: must be odd"));
  o = MatchOptions{};
  o.min_ncc = 0;
  EXPECT_THROW(PairMatcher{o}, StatusError);
}

TEST(PairMatcher, FeaturesFromOtherOptionsAreRefused) {
  const Pair p = MakePair(TextureParams{}, 400, 300, MakeAFromB(0, 1, 100, 0));
  MatchOptions other;
  other.max_corners = 200;
  const ImagePyramid pa = ImagePyramid::Build(p.a.view(), 3, 2.0);
  const ImagePyramid pb = ImagePyramid::Build(p.b.view(), 3, 2.0);
  const ImageFeatures fa = FeatureExtractor(other).Extract(pa);
  const ImageFeatures fb = FeatureExtractor(other).Extract(pb);
  EXPECT_THROW(PairMatcher(MatchOptions{}).Match(pa, fa, pb, fb), StatusError);
  EXPECT_TRUE(PairMatcher(other).Match(pa, fa, pb, fb).ok);
}

TEST(PairMatcher, TwoLevelsAndAFactorOfFourAlsoWork) {
  const Eigen::Matrix3d truth = MakeAFromB(1.0, 1.0, 500, 20);
  const Pair p = MakePair(TextureParams{}, 1200, 800, truth);
  MatchOptions o;
  o.levels = 2;
  o.downscale = 4;
  o.ransac_threshold_px = {1.5, 2.0};
  const PairMatch m = PairMatcher(o).Match(p.a.view(), p.b.view());
  PrintLevels(m);
  ASSERT_TRUE(m.ok) << m.failure;
  const double rms = RmsOverOverlap(m.a_from_b, truth, 1200, 800, 1200, 800);
  std::printf("  rms over overlap %.4f px\n", rms);
  EXPECT_LT(rms, 0.3);
}

// Not part of the suite (tests never assert wall time): run with
// --gtest_also_run_disabled_tests to time a 3000x2000 pair on the machine at hand.
TEST(PairMatcher, DISABLED_TimesA3000x2000Pair) {
  const Eigen::Matrix3d truth = MakeAFromB(1.0, 1.01, 1200, 40, 1e-6, 0);
  const Pair p = MakePair(TextureParams{}, 3000, 2000, truth);
  const PairMatcher matcher{MatchOptions{}};
  for (int threads : {1, 0}) {
    std::optional<tbb::global_control> limit;
    if (threads > 0) limit.emplace(tbb::global_control::max_allowed_parallelism, threads);
    const FeatureExtractor extractor{MatchOptions{}};
    const auto t0 = std::chrono::steady_clock::now();
    const ImagePyramid pa = ImagePyramid::Build(p.a.view(), 3, 2.0);
    const ImagePyramid pb = ImagePyramid::Build(p.b.view(), 3, 2.0);
    const ImageFeatures fa = extractor.Extract(pa);
    const ImageFeatures fb = extractor.Extract(pb);
    const auto t1 = std::chrono::steady_clock::now();
    const PairMatch m = matcher.Match(pa, fa, pb, fb);
    const auto t2 = std::chrono::steady_clock::now();
    ASSERT_TRUE(m.ok) << m.failure;
    PrintLevels(m);
    std::printf(
        "  %s: pyramids+features %.3f s (both images), match %.3f s, rms %.4f px, "
        "%d inliers\n",
        threads == 1 ? "1 thread" : "all threads", std::chrono::duration<double>(t1 - t0).count(),
        std::chrono::duration<double>(t2 - t1).count(),
        RmsOverOverlap(m.a_from_b, truth, 3000, 2000, 3000, 2000, 16), m.inliers);
  }
}

}  // namespace
}  // namespace soffit
