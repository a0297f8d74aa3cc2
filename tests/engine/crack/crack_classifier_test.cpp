// The OpenCV ml wrappers: each kind learns a separable problem, scores survive a save/load
// round trip, cross-validation keeps groups together, balancing.
#include "engine/crack/crack_classifier.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>

namespace soffit {
namespace {

// Cracks: dark (mu_i low) with a low r_i; background bright. Plus noise features.
CrackSamples Separable(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.f, 1.f);
  CrackSamples s;
  for (int i = 0; i < n; ++i) {
    const bool crack = i % 2 == 0;
    FeatureVector f{};
    for (float& v : f) v = noise(rng);
    f[kMeanIntensity] = (crack ? 60.f : 120.f) + 8 * noise(rng);
    f[kIntensityRatio] = (crack ? 0.6f : 1.0f) + 0.08f * noise(rng);
    s.Add(f, crack, i / 10);
  }
  return s;
}

class CrackClassifierTest : public ::testing::TestWithParam<ClassifierKind> {};

TEST_P(CrackClassifierTest, LearnsAndRoundTripsThroughAFile) {
  const CrackSamples train = Separable(600, 1), test = Separable(200, 2);
  ClassifierOptions o;
  o.kind = GetParam();
  CrackModelInfo info;
  info.provenance = "unit test";
  auto model = CrackClassifier::Train(train, o, info);
  ASSERT_TRUE(model.ok()) << model.status().message();
  std::vector<float> scores(test.size());
  (*model)->Score(test.features, scores);
  BlockConfusion c;
  for (size_t i = 0; i < test.size(); ++i) c.Add(test.labels[i], (*model)->IsCrack(scores[i]));
  EXPECT_GT(c.accuracy(), 0.95) << ClassifierName(GetParam());
  for (float s : scores) {
    EXPECT_GE(s, 0.f);
    EXPECT_LE(s, 1.f);
  }

  const std::filesystem::path path =
      std::filesystem::path(::testing::TempDir()) /
      (std::string("crack_model_") + ClassifierName(GetParam()) + ".yml.gz");
  ASSERT_TRUE((*model)->Save(path).ok());
  auto loaded = CrackClassifier::Load(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_EQ((*loaded)->kind(), GetParam());
  EXPECT_EQ((*loaded)->info().provenance, "unit test");
  EXPECT_EQ((*loaded)->info().training_samples, 600);
  std::vector<float> again(test.size());
  (*loaded)->Score(test.features, again);
  for (size_t i = 0; i < test.size(); ++i) EXPECT_NEAR(again[i], scores[i], 1e-5);
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Kinds, CrackClassifierTest,
                         ::testing::Values(ClassifierKind::kRandomForest, ClassifierKind::kBoost,
                                           ClassifierKind::kSvm));

TEST(CrackClassifierCvTest, CrossValidationScoresEverySampleOnce) {
  const CrackSamples s = Separable(400, 3);
  auto c = CrossValidate(s, ClassifierOptions{}, 10);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->total(), 400);
  EXPECT_GT(c->accuracy(), 0.95);
}

TEST(CrackClassifierCvTest, TooFewGroupsForTheFolds) {
  const CrackSamples s = Separable(40, 3);  // 4 groups
  EXPECT_FALSE(CrossValidate(s, ClassifierOptions{}, 10).ok());
}

TEST(CrackClassifierCvTest, BalanceKeepsEveryCrackAndAsManyBackgroundBlocks) {
  CrackSamples s;
  for (int i = 0; i < 100; ++i) s.Add(FeatureVector{}, i < 10, i);
  const CrackSamples b = BalanceSamples(s, 1);
  EXPECT_EQ(b.size(), 20u);
  EXPECT_EQ(b.positives(), 10u);
  const CrackSamples b2 = BalanceSamples(s, 1, 3.0);
  EXPECT_EQ(b2.size(), 40u);
}

TEST(CrackClassifierCvTest, LoadRejectsOtherFiles) {
  const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / "junk.yml";
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    std::fputs("%YAML:1.0\nfoo: 1\n", f);
    std::fclose(f);
  }
  auto r = CrackClassifier::Load(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("not a soffit crack model"), std::string::npos);
  EXPECT_EQ(CrackClassifier::Load("/nonexistent/model.yml").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace soffit
