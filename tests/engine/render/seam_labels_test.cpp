// SeamLabels: a sparse tiled layer of cell labels, and the full-resolution rule that turns it
// into owners (a partition; labels that name an invalid image leave the incoming owner).
#include "engine/render/seam_labels.h"

#include <gtest/gtest.h>

#include <vector>

namespace soffit {
namespace {

TEST(SeamLabelsTest, CellsAreStoredInTilesAllocatedOnDemand) {
  SeamLabels labels(10000, 3000, 8);  // 1250 x 375 cells, 20 x 6 tiles
  EXPECT_EQ(labels.cells_x(), 1250);
  EXPECT_EQ(labels.cells_y(), 375);
  const int64_t empty = labels.bytes();
  EXPECT_EQ(labels.at(5, 5), -1);
  labels.Set(5, 5, 7);
  labels.Set(1249, 374, 3);
  labels.Set(700, 200, -1);  // a -1 in an untouched tile allocates nothing
  EXPECT_EQ(labels.at(5, 5), 7);
  EXPECT_EQ(labels.at(1249, 374), 3);
  EXPECT_EQ(labels.at(6, 5), -1);
  EXPECT_EQ(labels.at(-1, 5), -1);
  EXPECT_EQ(labels.at(1250, 5), -1);
  EXPECT_EQ(labels.bytes() - empty, 2 * SeamLabels::kTile * SeamLabels::kTile * 4);
  EXPECT_GE(SeamLabels::MaxBytes(10000, 3000, 8), 1250 * 375 * 4);
  EXPECT_DOUBLE_EQ(labels.CellCentre(2), 19.5);
}

TEST(SeamLabelsTest, OwnersFollowTheLabelsWhereTheyNameAValidImage) {
  // Cells of 4 px over 64 x 16 pixels: image 3 labels cells x < 8, image 9 the rest, except
  // that the bottom cell row names image 5, which is not among the layers.
  SeamLabels labels(64, 16, 4);
  for (int64_t cy = 0; cy < 4; ++cy) {
    for (int64_t cx = 0; cx < 16; ++cx) labels.Set(cx, cy, cy == 3 ? 5 : (cx < 8 ? 3 : 9));
  }
  const PixelRect rect{0, 0, 64, 16};
  const std::vector<int> images = {3, 9};
  std::vector<uint8_t> both(64 * 16, 1), left(64 * 16, 1);
  for (int64_t y = 0; y < 16; ++y) {
    for (int64_t x = 40; x < 64; ++x) left[y * 64 + x] = 0;  // image 3 only up to x = 39
  }
  const std::vector<const uint8_t*> valid = {left.data(), both.data()};
  std::vector<int32_t> owner(64 * 16, 0);  // the "nearest-feature" owners: layer 0 everywhere
  for (int64_t y = 0; y < 16; ++y) {
    for (int64_t x = 40; x < 64; ++x) owner[y * 64 + x] = 1;
  }
  labels.Apply(rect, images, valid, owner.data());
  for (int64_t y = 0; y < 16; ++y) {
    for (int64_t x = 0; x < 64; ++x) {
      const int32_t o = owner[static_cast<size_t>(y * 64 + x)];
      // The label boundary lies between cell 7 (centre 29.5) and cell 8 (centre 33.5): the
      // bilinear shares are equal at x = 31.5, so x <= 31 goes to image 3. Rows down to
      // y = 13 still take a share from cell row 2 (centre 9.5); below the centre of cell row 3
      // (13.5) only image 5 and the outside are near, and the incoming owner stays.
      int32_t expect = x <= 31 ? 0 : 1;
      if (y >= 14) expect = x < 40 ? 0 : 1;
      ASSERT_EQ(o, expect) << "pixel (" << x << ", " << y << ")";
      ASSERT_TRUE(valid[static_cast<size_t>(o)][static_cast<size_t>(y * 64 + x)]);
    }
  }
}

}  // namespace
}  // namespace soffit
