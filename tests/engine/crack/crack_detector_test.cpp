// The block grid: blocks computed from a tile's planes equal those of the whole canvas, a
// drawn crack is found by the line fits, and block labels follow the truth mask.
#include "engine/crack/crack_detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace soffit {
namespace {

// Textured grey with a dark wavy crack, 1-3 px wide, across the image.
std::vector<uint8_t> CrackImage(int w, int h, std::vector<uint8_t>* truth) {
  std::mt19937 rng(4);
  std::normal_distribution<float> noise(0.f, 6.f);
  std::vector<uint8_t> img(w * h);
  truth->assign(w * h, 0);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double cy = h * 0.5 + 12 * std::sin(x * 0.03);
      const double half = 0.5 + 0.5 * (1 + std::sin(x * 0.01));
      const bool crack = std::abs(y - cy) <= half;
      const float v = (crack ? 70.f : 140.f) + noise(rng);
      img[y * w + x] = static_cast<uint8_t>(std::clamp(v, 0.f, 255.f));
      (*truth)[y * w + x] = crack ? 255 : 0;
    }
  }
  return img;
}

TEST(CrackDetectorTest, TileBlocksEqualWholeImageBlocks) {
  const int w = 300, h = 200;
  std::vector<uint8_t> truth;
  const std::vector<uint8_t> img = CrackImage(w, h, &truth);
  const CrackFeatureOptions o;
  const std::vector<CrackBlock> whole = AnalyzeImage(img.data(), w, h, w, o);
  const BlockGrid grid = BlockGrid::For(w, h, o.block_size);
  ASSERT_EQ(whole.size(), static_cast<size_t>(grid.blocks_x * grid.blocks_y));
  // Blocks 5..12 x 3..9 from a region around them only.
  const int64_t bx0 = 5, by0 = 3, bx1 = 12, by1 = 9;
  const PlaneRegion region =
      PlaneRegion::Around(bx0 * 15, by0 * 15, (bx1 - bx0) * 15, (by1 - by0) * 15);
  EXPECT_EQ(region.x0 % kCrackPyramidAlign, 0);
  const std::vector<float> pixels = ExtractRegion(img.data(), w, h, w, region);
  const CrackPlanes planes = ComputeCrackPlanes(pixels.data(), region.w, region.h, region.w);
  const std::vector<CrackBlock> part = AnalyzeBlocks(planes, region, w, h, bx0, by0, bx1, by1, o);
  ASSERT_EQ(part.size(), static_cast<size_t>((bx1 - bx0) * (by1 - by0)));
  for (const CrackBlock& b : part) {
    const CrackBlock& ref = whole[b.by * grid.blocks_x + b.bx];
    ASSERT_EQ(ref.bx, b.bx);
    ASSERT_EQ(ref.features.valid, b.features.valid);
    for (int f = 0; f < kCrackFeatureCount; ++f) {
      ASSERT_EQ(ref.features.values[f], b.features.values[f]) << b.bx << "," << b.by << " f" << f;
    }
    ASSERT_EQ(ref.features.pyramid_line.x0, b.features.pyramid_line.x0);
    ASSERT_EQ(ref.features.width_px, b.features.width_px);
  }
}

TEST(CrackDetectorTest, GridClipsPartialBlocks) {
  const BlockGrid g = BlockGrid::For(480, 320, 15);
  EXPECT_EQ(g.blocks_x, 32);
  EXPECT_EQ(g.blocks_y, 22);                          // 21 whole rows and a 5-px one
  EXPECT_EQ(BlockGrid::For(31, 31, 15).blocks_x, 2);  // a 1-px remainder is dropped
}

TEST(CrackDetectorTest, LinesLieOnTheCrackAndLabelsFollowTheMask) {
  const int w = 300, h = 200;
  std::vector<uint8_t> truth;
  const std::vector<uint8_t> img = CrackImage(w, h, &truth);
  const std::vector<CrackBlock> blocks = AnalyzeImage(img.data(), w, h, w, CrackFeatureOptions{});
  const std::vector<BlockLabel> labels =
      LabelBlocks(blocks, 15, truth.data(), w, h, w, BlockLabelOptions{});
  int crack = 0, background = 0, crossing = 0;
  for (size_t i = 0; i < blocks.size(); ++i) {
    const CrackBlock& b = blocks[i];
    bool touches = false;
    for (int y = 0; y < b.h; ++y) {
      for (int x = 0; x < b.w; ++x) touches |= truth[(b.by * 15 + y) * w + b.bx * 15 + x] != 0;
    }
    crossing += touches;
    if (labels[i] == BlockLabel::kCrack) ++crack;
    if (labels[i] == BlockLabel::kBackground) {
      ++background;
      EXPECT_FALSE(touches);
    }
  }
  // The crack crosses 20 block columns; nearly every block it crosses has its line on it.
  EXPECT_GE(crossing, 20);
  EXPECT_GE(crack, crossing * 8 / 10);
  EXPECT_GT(background, 150);
}

TEST(CrackDetectorTest, UncertainTruthPixelsMakeNeitherLabel) {
  const int w = 60, h = 60;
  std::vector<uint8_t> truth;
  const std::vector<uint8_t> img = CrackImage(w, h, &truth);
  for (uint8_t& t : truth) t = t ? 128 : 0;  // every crack pixel uncertain
  const std::vector<CrackBlock> blocks = AnalyzeImage(img.data(), w, h, w, CrackFeatureOptions{});
  const std::vector<BlockLabel> labels =
      LabelBlocks(blocks, 15, truth.data(), w, h, w, BlockLabelOptions{});
  for (BlockLabel l : labels) EXPECT_NE(l, BlockLabel::kCrack);
}

}  // namespace
}  // namespace soffit
