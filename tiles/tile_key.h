// TileKey: the name of one tile in the tile cache and the tile store.
//
// A tile is named by (layer, level, tx, ty): `layer` is a cache layer (one per canvas, see
// TileCache::RegisterLayer), `level` the pyramid level the canvas stands for (0 for a plain
// canvas), and (tx, ty) the tile's column and row. The four fields pack into one uint64_t so
// that a key hashes, compares and travels (files, MPI) as one word.
//
// Bit widths: layer 8 | level 6 | tx 25 | ty 25 = 64 bits. 2^25 tiles of 256 pixels is 8.6
// gigapixels per side, so canvases of 10+ gigapixels (and far wider strips) fit at tile size
// 256 and up; 6 level bits cover the 34 levels of such a pyramid; 256 layers cover every
// stage's canvases at once. Pack() assumes the fields are in range (IsValid()); the cache and
// the canvases check ranges where keys are made from user sizes.
//
// Thread safety: a plain value.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>

namespace soffit {

struct TileKey {
  static constexpr int kLayerBits = 8;
  static constexpr int kLevelBits = 6;
  static constexpr int kCoordBits = 25;
  static constexpr uint32_t kMaxLayer = (1u << kLayerBits) - 1;
  static constexpr uint32_t kMaxLevel = (1u << kLevelBits) - 1;
  static constexpr uint32_t kMaxCoord = (1u << kCoordBits) - 1;

  uint32_t layer = 0;
  uint32_t level = 0;
  uint32_t tx = 0;
  uint32_t ty = 0;

  constexpr bool IsValid() const {
    return layer <= kMaxLayer && level <= kMaxLevel && tx <= kMaxCoord && ty <= kMaxCoord;
  }

  // Layout, most significant first: layer, level, ty, tx. Keys of one layer and level sort
  // in raster order, which is also the order the store's index prefers.
  constexpr uint64_t Pack() const {
    return (uint64_t{layer} << kLayerShift) | (uint64_t{level} << kLevelShift) |
           (uint64_t{ty} << kTyShift) | uint64_t{tx};
  }

  static constexpr TileKey Unpack(uint64_t packed) {
    TileKey k;
    k.layer = static_cast<uint32_t>(packed >> kLayerShift) & kMaxLayer;
    k.level = static_cast<uint32_t>(packed >> kLevelShift) & kMaxLevel;
    k.ty = static_cast<uint32_t>(packed >> kTyShift) & kMaxCoord;
    k.tx = static_cast<uint32_t>(packed) & kMaxCoord;
    return k;
  }

  friend constexpr bool operator==(const TileKey&, const TileKey&) = default;

  // "L3/z2/(17,4)": layer 3, level 2, column 17, row 4.
  std::string ToString() const;

 private:
  static constexpr int kTyShift = kCoordBits;
  static constexpr int kLevelShift = 2 * kCoordBits;
  static constexpr int kLayerShift = 2 * kCoordBits + kLevelBits;
};

static_assert(TileKey::kLayerBits + TileKey::kLevelBits + 2 * TileKey::kCoordBits == 64,
              "a TileKey packs into exactly one uint64_t");
static_assert((uint64_t{TileKey::kMaxCoord} + 1) * 256 >= 8'000'000'000ull,
              "at tile size 256 a canvas side may reach 8 gigapixels");
static_assert(TileKey::kMaxLevel + 1 >= 34, "levels of a 2^33-pixel-wide pyramid fit");
static_assert(TileKey::Unpack(TileKey{255, 63, TileKey::kMaxCoord, TileKey::kMaxCoord}.Pack()) ==
                  TileKey{255, 63, TileKey::kMaxCoord, TileKey::kMaxCoord},
              "pack/unpack round trip at the field maxima");
static_assert(TileKey{1, 0, 0, 0}.Pack() == uint64_t{1} << 56, "layer in the top byte");

std::ostream& operator<<(std::ostream& os, const TileKey& key);

// For unordered containers: a 64-bit mix (splitmix64's finaliser) so that neighbouring tiles,
// whose packed keys differ in the low bits only, spread over shards and buckets.
struct TileKeyHash {
  static constexpr uint64_t Mix(uint64_t x) {
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ull;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebull;
    x ^= x >> 31;
    return x;
  }
  size_t operator()(const TileKey& k) const { return static_cast<size_t>(Mix(k.Pack())); }
};

}  // namespace soffit
