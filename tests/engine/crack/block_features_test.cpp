// Each STRUM feature against a block whose planes are set by hand, so the expected value is
// computed here from the test's own formulas, independently of the feature code.
#include "engine/crack/block_features.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace soffit {
namespace {

constexpr int kPlane = 64;
constexpr int kBx = 24, kBy = 20;  // the block's top-left pixel in the planes
constexpr int kB = 15;
constexpr int kRow = 7;  // the dark line, block row

// Background values all distinct and above the line's, so the 10th percentile (23 of 225
// pixels) is the 15 line pixels plus the 8 darkest background pixels (block row 0, x 0..7).
float Background(int x, int y) { return 100.f + 0.1f * (x + kB * y); }

CrackPlanes HandBlock() {
  CrackPlanes p;
  p.intensity = FloatPlane(kPlane, kPlane);
  p.gradient = FloatPlane(kPlane, kPlane);
  for (int k = 0; k < 3; ++k) p.level[k] = FloatPlane(kPlane, kPlane);
  p.pyramid = FloatPlane(kPlane, kPlane);
  for (int y = 0; y < kPlane; ++y) {
    for (int x = 0; x < kPlane; ++x) {
      p.intensity.at(x, y) = 200.f;
      p.pyramid.at(x, y) = 5.f;
    }
  }
  for (int y = 0; y < kB; ++y) {
    for (int x = 0; x < kB; ++x) {
      const bool line = y == kRow;
      p.intensity.at(kBx + x, kBy + y) = line ? 40.f + x : Background(x, y);
      p.gradient.at(kBx + x, kBy + y) = line ? (x % 2 == 0 ? 2.f : 4.f) : 9.f;
      p.level[0].at(kBx + x, kBy + y) = line ? -6.f : 1.f;
      p.level[1].at(kBx + x, kBy + y) = line ? -12.f + 0.5f * x : 1.f;
      p.level[2].at(kBx + x, kBy + y) = line ? -12.f : 1.f;
      p.pyramid.at(kBx + x, kBy + y) = line ? -10.f : 0.01f * (x + kB * y);
    }
  }
  return p;
}

TEST(BlockFeaturesTest, EachFeatureMatchesTheHandComputedValue) {
  const CrackPlanes p = HandBlock();
  const BlockFeatures f = ComputeBlockFeatures(p, kBx, kBy, kB, kB, CrackFeatureOptions{}, 1);
  ASSERT_TRUE(f.valid);

  // Both lines are block row 7, cut to the block: (0, 7) to (14, 7); 15 samples at integers.
  for (const CrackSegment& s : {f.pyramid_line, f.intensity_line}) {
    EXPECT_NEAR(s.y0, kRow, 1e-4);
    EXPECT_NEAR(s.y1, kRow, 1e-4);
    EXPECT_NEAR(std::min(s.x0, s.x1), 0, 1e-4);
    EXPECT_NEAR(std::max(s.x0, s.x1), 14, 1e-4);
  }

  // Intensity along the line: 40 + x, x = 0..14.
  double mean = 0, sq = 0;
  for (int x = 0; x < kB; ++x) mean += 40.0 + x;
  mean /= kB;
  for (int x = 0; x < kB; ++x) sq += (40.0 + x - mean) * (40.0 + x - mean);
  EXPECT_NEAR(f.values[kMeanIntensity], 47.0, 1e-4);
  EXPECT_NEAR(f.values[kMeanIntensity], mean, 1e-4);
  EXPECT_NEAR(f.values[kIntensityStd], std::sqrt(sq / kB), 1e-4);  // sqrt(224 / 12)
  EXPECT_NEAR(f.values[kIntensityStd], std::sqrt(224.0 / 12.0), 1e-4);

  // Gradient along the line: 2 at the 8 even x, 4 at the 7 odd x.
  const double g_mean = (8 * 2.0 + 7 * 4.0) / 15.0;
  const double g_var = (8 * 4.0 + 7 * 16.0) / 15.0 - g_mean * g_mean;
  EXPECT_NEAR(f.values[kMeanGradient], g_mean, 1e-4);
  EXPECT_NEAR(f.values[kGradientStd], std::sqrt(g_var), 1e-4);

  // r_i: mean on the line over the block's mean intensity.
  double block_sum = 0;
  for (int y = 0; y < kB; ++y) {
    for (int x = 0; x < kB; ++x) block_sum += y == kRow ? 40.0 + x : Background(x, y);
  }
  EXPECT_NEAR(f.values[kIntensityRatio], 47.0 / (block_sum / (kB * kB)), 1e-5);

  // Scale space along the line: L1 = -6, L2 = -12 + x / 2 (-12 .. -5), L3 = -12.
  EXPECT_NEAR(f.values[kPyramidMax], -5.0, 1e-4);
  EXPECT_NEAR(f.values[kPyramidMin], -12.0, 1e-4);
  EXPECT_NEAR(f.values[kLevel1Mean], -6.0, 1e-4);
  EXPECT_NEAR(f.values[kLevel2Mean], -12.0 + 0.5 * 7, 1e-4);
  EXPECT_NEAR(f.values[kLevel3Mean], -12.0, 1e-4);

  // A one-pixel line: half depth is crossed about half a pixel either side.
  EXPECT_NEAR(f.width_px, 1.0, 0.2);
}

TEST(BlockFeaturesTest, WidthOfAFivePixelBand) {
  CrackPlanes p = HandBlock();
  for (int y = kRow - 2; y <= kRow + 2; ++y) {
    for (int x = -10; x < kB + 10; ++x) p.intensity.at(kBx + x, kBy + y) = 40.f;
  }
  // Bright enough around the band that the background (block median) is well above it.
  const BlockFeatures f = ComputeBlockFeatures(p, kBx, kBy, kB, kB, CrackFeatureOptions{}, 1);
  ASSERT_TRUE(f.valid);
  // The band's edges are at +-2.5 px from its centre row, where the profile jumps from 40 to
  // about 100: half depth (~70) is crossed at the edges, so the width is 5 px.
  EXPECT_NEAR(f.width_px, 5.0, 0.35);
}

TEST(BlockFeaturesTest, ClippedBlockAtTheCanvasEdge) {
  const CrackPlanes p = HandBlock();
  const BlockFeatures f = ComputeBlockFeatures(p, kBx, kBy, kB, 9, CrackFeatureOptions{}, 1);
  ASSERT_TRUE(f.valid);
  EXPECT_NEAR(f.pyramid_line.y0, kRow, 1e-4);
}

TEST(BlockFeaturesTest, FeatureSets) {
  EXPECT_EQ(FeatureIndices(FeatureSet::kStrum9).size(), 9u);
  EXPECT_EQ(FeatureIndices(FeatureSet::kAll10).size(), 10u);
  const std::vector<int> strum = FeatureIndices(FeatureSet::kStrum9);
  EXPECT_EQ(std::count(strum.begin(), strum.end(), kIntensityStd), 0);
  EXPECT_STREQ(CrackFeatureName(kIntensityRatio), "r_i");
  EXPECT_FALSE(ParseFeatureSet("nine").ok());
}

TEST(BlockFeaturesTest, OptionsAreChecked) {
  CrackFeatureOptions o;
  EXPECT_TRUE(o.Check().ok());
  o.block_size = 2;
  EXPECT_FALSE(o.Check().ok());
  o = CrackFeatureOptions{};
  o.percentile = 1.5;
  EXPECT_FALSE(o.Check().ok());
}

}  // namespace
}  // namespace soffit
