// MultiBandRegionBlender's scratch belongs to the blender: blending on TBB's workers and then
// destroying the blender leaves the heap as it was. (Thread-local arenas stayed on the workers,
// which outlive a render, and sat under the next stage of `soffit mosaic`.)
#include "engine/render/multiband_region_blender.h"

#include <gtest/gtest.h>
#include <malloc.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace soffit {
namespace {

// Bytes the program holds from malloc: small chunks in the arenas plus mmapped large ones.
int64_t HeapInUse() {
  const struct mallinfo2 m = mallinfo2();
  return static_cast<int64_t>(m.uordblks + m.hblkhd);
}

TEST(MultiBandRegionBlender, FreesItsArenasWithIt) {
  constexpr int kSize = 768, kBands = 6, kTiles = 8;
  // Two half-overlapping layers with a gain step, each owning its half.
  std::vector<float> rgb[2], weight[2];
  std::vector<uint8_t> valid[2];
  for (int l = 0; l < 2; ++l) {
    rgb[l].resize(size_t{kSize} * kSize * 3);
    weight[l].resize(size_t{kSize} * kSize);
    valid[l].resize(size_t{kSize} * kSize);
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        const size_t i = size_t(y) * kSize + x;
        valid[l][i] = l == 0 ? x < 2 * kSize / 3 : x >= kSize / 3;
        weight[l][i] = (l == 0) == (x < kSize / 2) ? 1.0f : 0.0f;
        for (int c = 0; c < 3; ++c) {
          rgb[l][i * 3 + c] = (l == 0 ? 0.4f : 0.5f) + 0.1f * std::sin(0.05f * x + 0.03f * y + c);
        }
      }
    }
  }
  const std::vector<BlendLayer> layers = {{rgb[0].data(), weight[0].data(), valid[0].data()},
                                          {rgb[1].data(), weight[1].data(), valid[1].data()}};
  std::vector<std::vector<float>> out(kTiles, std::vector<float>(size_t{kSize} * kSize * 3));
  std::vector<std::vector<float>> alpha(kTiles, std::vector<float>(size_t{kSize} * kSize));
  tbb::parallel_for(0, kTiles, [](int) {});  // TBB's workers and their own state, up front

  const int64_t before = HeapInUse();
  {
    const MultiBandRegionBlender blender(kBands);
    const int64_t scratch = blender.ScratchBytes(kSize, kSize, kSize, kSize, 2);
    ASSERT_GT(scratch, int64_t{8} << 20) << "too small to tell an arena from noise";
    tbb::parallel_for(0, kTiles, [&](int t) {
      blender.Blend(0, 0, kSize, kSize, BlendRect{0, 0, kSize, kSize}, layers, out[t].data(),
                    alpha[t].data());
    });
    EXPECT_GE(HeapInUse() - before, scratch / 2) << "the blender should hold its arenas";
  }
  EXPECT_LT(HeapInUse() - before, int64_t{1} << 20);
  // And it blended: the covered middle is the layers' level, not zero.
  EXPECT_GT(out[kTiles - 1][(size_t{kSize / 2} * kSize + kSize / 2) * 3], 0.3f);
}

}  // namespace
}  // namespace soffit
