// Density windows and colours: the block range of a window, the colour map's ends, the legend.
#include "engine/crack/crack_density.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace soffit {
namespace {

TEST(CrackDensityTest, WindowHoldsTheBlocksWhoseCentresItCovers) {
  DensityOptions o;
  o.block_size = 15;
  o.mm_per_pixel = 0.5;
  o.window_mm = 30;  // 60 px
  for (int64_t p : {0, 7, 29, 30, 31, 100, 451}) {
    int64_t b0, b1;
    WindowBlocks(p, o, &b0, &b1);
    // Centres at 15k + 7 within [p - 30, p + 30].
    for (int64_t k = b0 - 2; k < b1 + 2; ++k) {
      const double c = 15.0 * k + 7;
      const bool in = c >= p - 30 && c <= p + 30;
      EXPECT_EQ(in, k >= b0 && k < b1) << "pixel " << p << " block " << k;
    }
  }
}

TEST(CrackDensityTest, ViridisEndsAndTransparentNoData) {
  const auto lo = Viridis(0), hi = Viridis(1), mid = Viridis(0.5);
  // matplotlib: viridis(0) = #440154, viridis(0.5) = #21918c, viridis(1) = #fde725.
  EXPECT_NEAR(lo[0], 0x44, 4);
  EXPECT_NEAR(lo[1], 0x01, 4);
  EXPECT_NEAR(lo[2], 0x54, 4);
  EXPECT_NEAR(mid[0], 0x21, 4);
  EXPECT_NEAR(mid[1], 0x91, 4);
  EXPECT_NEAR(mid[2], 0x8c, 4);
  EXPECT_NEAR(hi[0], 0xfd, 4);
  EXPECT_NEAR(hi[1], 0xe7, 4);
  EXPECT_NEAR(hi[2], 0x25, 6);
  EXPECT_EQ(HeatmapColour(-1, 0.1)[3], 0);
  EXPECT_EQ(HeatmapColour(0.5f, 0.1)[0], hi[0]);  // saturates at density_max
}

TEST(CrackDensityTest, LegendFiles) {
  const auto dir = std::filesystem::path(::testing::TempDir());
  ASSERT_TRUE(WriteDensityLegend(dir / "legend.svg", dir / "legend.png", DensityOptions{}).ok());
  EXPECT_GT(std::filesystem::file_size(dir / "legend.svg"), 500u);
  EXPECT_GT(std::filesystem::file_size(dir / "legend.png"), 100u);
}

}  // namespace
}  // namespace soffit
