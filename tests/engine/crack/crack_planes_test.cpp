// The Laplacian pyramid planes: REDUCE/EXPAND against hand values, flat images give zero
// levels, and a region cut from a larger canvas with the halo gives bit-identical planes.
#include "engine/crack/crack_planes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace soffit {
namespace {

TEST(CrackPlanesTest, ReduceIsTheBinomialKernelAtEvenSamples) {
  // One row of an impulse: REDUCE of [0 0 0 0 16 0 0 0] (x = 4) along x. The vertical pass of
  // a constant-in-y image is the identity, so the row shows the horizontal kernel.
  FloatPlane in(8, 2);
  for (int y = 0; y < 2; ++y) in.at(4, y) = 16.f;
  const FloatPlane out = PyramidReduce(in);
  ASSERT_EQ(out.width, 4);
  ASSERT_EQ(out.height, 1);
  // Output x samples input 2x-2..2x+2 with weights 1 4 6 4 1 (/16).
  EXPECT_FLOAT_EQ(out.at(0, 0), 0.f);
  EXPECT_FLOAT_EQ(out.at(1, 0), 1.f);  // 2x+2 = 4: weight 1
  EXPECT_FLOAT_EQ(out.at(2, 0), 6.f);  // 2x = 4: weight 6
  EXPECT_FLOAT_EQ(out.at(3, 0), 1.f);  // 2x-2 = 4
}

TEST(CrackPlanesTest, ExpandInterpolates) {
  FloatPlane in(3, 1);
  in.at(0, 0) = 8.f;
  in.at(1, 0) = 16.f;
  in.at(2, 0) = 0.f;
  const FloatPlane out = PyramidExpand(in, 6, 2);
  // Even outputs (1 6 1)/8 of their input neighbourhood, odd outputs the mean of two.
  EXPECT_FLOAT_EQ(out.at(0, 0), (8 + 6 * 8 + 16) / 8.f);
  EXPECT_FLOAT_EQ(out.at(1, 0), (8 + 16) / 2.f);
  EXPECT_FLOAT_EQ(out.at(2, 0), (8 + 6 * 16 + 0) / 8.f);
  EXPECT_FLOAT_EQ(out.at(3, 0), (16 + 0) / 2.f);
  EXPECT_FLOAT_EQ(out.at(4, 0), (16 + 0 + 0) / 8.f);
  EXPECT_FLOAT_EQ(out.at(5, 0), 0.f);
  EXPECT_FLOAT_EQ(out.at(5, 1), 0.f);
}

TEST(CrackPlanesTest, FlatImageHasZeroLevelsAndGradient) {
  std::vector<float> grey(64 * 48, 120.f);
  const CrackPlanes p = ComputeCrackPlanes(grey.data(), 64, 48, 64);
  for (int k = 0; k < 3; ++k) {
    for (float v : p.level[k].values) EXPECT_NEAR(v, 0.f, 1e-4f);
  }
  for (float v : p.gradient.values) EXPECT_FLOAT_EQ(v, 0.f);
  for (float v : p.pyramid.values) EXPECT_NEAR(v, 0.f, 1e-4f);
}

TEST(CrackPlanesTest, GradientIsCentralDifference) {
  std::vector<float> grey(32 * 32);
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) grey[y * 32 + x] = 3.f * x + 4.f * y;
  }
  const CrackPlanes p = ComputeCrackPlanes(grey.data(), 32, 32, 32);
  EXPECT_FLOAT_EQ(p.gradient.at(10, 10), 5.f);  // |(3, 4)|
}

TEST(CrackPlanesTest, DarkLineIsNegativeInThePyramidValue) {
  std::vector<float> grey(64 * 64, 150.f);
  for (int x = 0; x < 64; ++x) grey[32 * 64 + x] = 60.f;
  const CrackPlanes p = ComputeCrackPlanes(grey.data(), 64, 64, 64);
  EXPECT_LT(p.pyramid.at(32, 32), -5.f);
  EXPECT_LT(p.pyramid.at(32, 32), p.pyramid.at(32, 26));
  for (int k = 0; k < 3; ++k) EXPECT_LT(p.level[k].at(32, 32), 0.f) << "level " << k + 1;
}

TEST(CrackPlanesTest, RegionWithHaloMatchesTheWholeCanvasBitForBit) {
  const int w = 384, h = 320;
  std::vector<float> canvas(w * h);
  uint64_t s = 12345;
  for (float& v : canvas) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    v = static_cast<float>((s >> 33) % 256);
  }
  const CrackPlanes whole = ComputeCrackPlanes(canvas.data(), w, h, w);
  // A region at an aligned origin, with a halo around the part compared.
  const int rx = 96, ry = 64, rw = 256, rh = 224;
  const CrackPlanes part = ComputeCrackPlanes(canvas.data() + ry * w + rx, rw, rh, w);
  for (int y = kCrackHalo; y < rh - kCrackHalo; ++y) {
    for (int x = kCrackHalo; x < rw - kCrackHalo; ++x) {
      ASSERT_EQ(part.pyramid.at(x, y), whole.pyramid.at(rx + x, ry + y)) << x << "," << y;
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(part.level[k].at(x, y), whole.level[k].at(rx + x, ry + y));
      }
      ASSERT_EQ(part.gradient.at(x, y), whole.gradient.at(rx + x, ry + y));
    }
  }
}

}  // namespace
}  // namespace soffit
