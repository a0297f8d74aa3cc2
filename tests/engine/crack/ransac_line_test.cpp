// RANSAC line fitting: a planted line is found under 30% outliers, deterministically.
#include "engine/crack/ransac_line.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace soffit {
namespace {

// Points on y = 0.4 x + 3 (with +-0.2 px noise) and 30% uniform outliers in a 15x15 block.
std::vector<Point2f> Planted(int n, double outlier_fraction, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 14.f), noise(-0.2f, 0.2f);
  std::vector<Point2f> pts;
  const int outliers = static_cast<int>(std::lround(n * outlier_fraction));
  for (int i = 0; i < n - outliers; ++i) {
    const float x = u(rng) * 0.75f;
    pts.push_back({x, 0.4f * x + 3.f + noise(rng)});
  }
  for (int i = 0; i < outliers; ++i) pts.push_back({u(rng), u(rng)});
  return pts;
}

void ExpectPlantedLine(const RansacLine& line) {
  ASSERT_TRUE(line.valid);
  // Direction parallel to (1, 0.4), and the line through (5, 5) and (0, 3): within what 16
  // points with +-0.2 px noise over 10 px determine.
  const double norm = std::hypot(1.0, 0.4);
  EXPECT_NEAR(std::abs(line.dx * 0.4 / norm - line.dy * 1.0 / norm), 0.0, 0.1);  // 6 degrees
  EXPECT_LT(line.Distance(5.0, 5.0), 0.4);
  EXPECT_LT(line.Distance(0.0, 3.0), 0.4);
}

TEST(RansacLineTest, FindsPlantedLineUnderThirtyPercentOutliersExhaustively) {
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const std::vector<Point2f> pts = Planted(23, 0.3, seed);  // 253 pairs: every pair tried
    const RansacLine line = FitLineRansac(pts, RansacLineOptions{}, 7);
    SCOPED_TRACE(seed);
    ExpectPlantedLine(line);
    EXPECT_GE(line.inliers, 16);
  }
}

TEST(RansacLineTest, FindsPlantedLineUnderThirtyPercentOutliersBySampling) {
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const std::vector<Point2f> pts = Planted(90, 0.3, seed);  // 4005 pairs: 300 sampled
    const RansacLine line = FitLineRansac(pts, RansacLineOptions{}, seed);
    SCOPED_TRACE(seed);
    ExpectPlantedLine(line);
  }
}

TEST(RansacLineTest, LeastSquaresWouldMissTheLine) {
  // The reason for RANSAC (the paper's Fig. 7): outliers drag a least-squares fit away.
  double ls_error = 0, ransac_error = 0;
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const std::vector<Point2f> pts = Planted(23, 0.3, seed);
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (const Point2f& p : pts) {
      sx += p.x;
      sy += p.y;
      sxx += p.x * p.x;
      sxy += p.x * p.y;
    }
    const double n = static_cast<double>(pts.size());
    ls_error += std::abs((n * sxy - sx * sy) / (n * sxx - sx * sx) - 0.4);
    const RansacLine line = FitLineRansac(pts, RansacLineOptions{}, 1);
    ransac_error += std::abs(line.dy / line.dx - 0.4);
  }
  EXPECT_GT(ls_error, 4 * ransac_error);
}

TEST(RansacLineTest, SameInputSameLine) {
  const std::vector<Point2f> pts = Planted(90, 0.3, 5);
  const RansacLine a = FitLineRansac(pts, RansacLineOptions{}, 99);
  const RansacLine b = FitLineRansac(pts, RansacLineOptions{}, 99);
  EXPECT_EQ(a.px, b.px);
  EXPECT_EQ(a.dy, b.dy);
}

TEST(RansacLineTest, TooFewPointsIsInvalid) {
  const std::vector<Point2f> one = {{1, 1}};
  EXPECT_FALSE(FitLineRansac(one, RansacLineOptions{}, 1).valid);
  const std::vector<Point2f> same = {{1, 1}, {1, 1}};
  EXPECT_FALSE(FitLineRansac(same, RansacLineOptions{}, 1).valid);
}

}  // namespace
}  // namespace soffit
