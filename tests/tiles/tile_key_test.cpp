#include "tiles/tile_key.h"

#include <gtest/gtest.h>

#include <random>
#include <sstream>
#include <unordered_set>

namespace soffit {
namespace {

TEST(TileKeyTest, PackUnpackRoundTripsAtExtremesAndRandomly) {
  const TileKey extremes[] = {
      {0, 0, 0, 0},
      {TileKey::kMaxLayer, TileKey::kMaxLevel, TileKey::kMaxCoord, TileKey::kMaxCoord},
      {TileKey::kMaxLayer, 0, 0, 0},
      {0, TileKey::kMaxLevel, 0, 0},
      {0, 0, TileKey::kMaxCoord, 0},
      {0, 0, 0, TileKey::kMaxCoord},
  };
  for (const TileKey& k : extremes) {
    ASSERT_TRUE(k.IsValid()) << k;
    EXPECT_EQ(TileKey::Unpack(k.Pack()), k);
  }
  std::mt19937_64 rng(7);
  for (int i = 0; i < 100000; ++i) {
    TileKey k{static_cast<uint32_t>(rng() & TileKey::kMaxLayer),
              static_cast<uint32_t>(rng() & TileKey::kMaxLevel),
              static_cast<uint32_t>(rng() & TileKey::kMaxCoord),
              static_cast<uint32_t>(rng() & TileKey::kMaxCoord)};
    ASSERT_EQ(TileKey::Unpack(k.Pack()), k) << k;
    const uint64_t packed = rng();
    ASSERT_EQ(TileKey::Unpack(packed).Pack(), packed);  // every word is some key
  }
}

TEST(TileKeyTest, FieldsDoNotOverlap) {
  // Each field alone sets a disjoint group of bits, and together they fill the word.
  const uint64_t layer = TileKey{TileKey::kMaxLayer, 0, 0, 0}.Pack();
  const uint64_t level = TileKey{0, TileKey::kMaxLevel, 0, 0}.Pack();
  const uint64_t tx = TileKey{0, 0, TileKey::kMaxCoord, 0}.Pack();
  const uint64_t ty = TileKey{0, 0, 0, TileKey::kMaxCoord}.Pack();
  EXPECT_EQ(layer & level, 0u);
  EXPECT_EQ((layer | level) & (tx | ty), 0u);
  EXPECT_EQ(tx & ty, 0u);
  EXPECT_EQ(layer | level | tx | ty, ~uint64_t{0});
}

TEST(TileKeyTest, ValidityFollowsBitWidths) {
  EXPECT_FALSE((TileKey{TileKey::kMaxLayer + 1, 0, 0, 0}.IsValid()));
  EXPECT_FALSE((TileKey{0, TileKey::kMaxLevel + 1, 0, 0}.IsValid()));
  EXPECT_FALSE((TileKey{0, 0, TileKey::kMaxCoord + 1, 0}.IsValid()));
  EXPECT_FALSE((TileKey{0, 0, 0, TileKey::kMaxCoord + 1}.IsValid()));
  // 10 gigapixels at tile size 256, even as a 1:100 strip, fits.
  const uint64_t side = 1'000'000;  // x 10'000 = 10 gigapixels
  EXPECT_LE(side / 256, TileKey::kMaxCoord);
}

TEST(TileKeyTest, PrintsItself) {
  const TileKey k{3, 2, 17, 4};
  EXPECT_EQ(k.ToString(), "L3/z2/(17,4)");
  std::ostringstream os;
  os << k;
  EXPECT_EQ(os.str(), "L3/z2/(17,4)");
  EXPECT_EQ(::testing::PrintToString(k), "L3/z2/(17,4)");  // gtest failure messages
}

TEST(TileKeyTest, HashSpreadsNeighbouringTiles) {
  // Neighbouring tiles differ in the low bits; the mix must still spread them over shards.
  std::unordered_set<uint64_t> shards;
  for (uint32_t ty = 0; ty < 8; ++ty) {
    for (uint32_t tx = 0; tx < 8; ++tx) {
      shards.insert(TileKeyHash{}(TileKey{0, 0, tx, ty}) & 63);
    }
  }
  EXPECT_GE(shards.size(), 30u);  // 64 keys over 64 shards: ~40 distinct expected
}

}  // namespace
}  // namespace soffit
