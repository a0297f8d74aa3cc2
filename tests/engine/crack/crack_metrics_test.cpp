// Block confusion and pixel scores, strict and with tolerance, on hand-made masks.
#include "engine/crack/crack_metrics.h"

#include <gtest/gtest.h>

#include <vector>

namespace soffit {
namespace {

TEST(CrackMetricsTest, BlockConfusion) {
  BlockConfusion c;
  c.Add(true, true);
  c.Add(true, true);
  c.Add(true, false);
  c.Add(false, true);
  c.Add(false, false);
  EXPECT_DOUBLE_EQ(c.accuracy(), 3.0 / 5.0);
  EXPECT_DOUBLE_EQ(c.sensitivity(), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(c.precision(), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(c.specificity(), 0.5);
}

TEST(CrackMetricsTest, PixelScoresStrictAndTolerant) {
  const int w = 20, h = 10;
  std::vector<uint8_t> truth(w * h, 0), det(w * h, 0);
  for (int x = 0; x < 10; ++x) truth[5 * w + x] = 255;  // 10 truth pixels on row 5
  for (int x = 0; x < 10; ++x) det[7 * w + x] = 255;    // the same, two rows down
  det[0] = 255;                                         // a false alarm far away
  const PixelScore strict = ScorePixels(det.data(), truth.data(), w, h, 0);
  EXPECT_EQ(strict.detected, 11);
  EXPECT_EQ(strict.truth, 10);
  EXPECT_EQ(strict.detected_correct, 0);
  EXPECT_DOUBLE_EQ(strict.f1(), 0.0);
  const PixelScore tol = ScorePixels(det.data(), truth.data(), w, h, 2);
  EXPECT_EQ(tol.detected_correct, 10);
  EXPECT_EQ(tol.truth_found, 10);
  EXPECT_DOUBLE_EQ(tol.precision(), 10.0 / 11.0);
  EXPECT_DOUBLE_EQ(tol.recall(), 1.0);
  const PixelScore tight = ScorePixels(det.data(), truth.data(), w, h, 1);
  EXPECT_EQ(tight.detected_correct, 0);
}

}  // namespace
}  // namespace soffit
