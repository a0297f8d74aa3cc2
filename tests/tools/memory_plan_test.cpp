#include "tools/memory_plan.h"

#include <gtest/gtest.h>

namespace soffit {
namespace {

TEST(MemoryPlan, PartsFitTheBudget) {
  for (int64_t mib : {256, 512, 1024, 4096}) {
    const int64_t budget = mib << 20;
    const MemoryPlan p = PlanMemory(budget, 256 * 256 * 3, 2);
    EXPECT_LE(kFixedOverheadBytes + p.scratch + p.image_cache + p.tile_cache, budget) << mib;
    EXPECT_GT(p.tile_cache, p.image_cache);
  }
}

TEST(MemoryPlan, MinimumBudgetIsTheSmallestThatGivesTheTileCache) {
  for (int64_t need : {int64_t{32} << 20, int64_t{100} << 20, int64_t{1} << 30}) {
    const int64_t tile = 128 * 128 * 3;
    const int64_t budget = MinimumBudget(need, tile, 2);
    EXPECT_GE(PlanMemory(budget, tile, 2).tile_cache, need);
    EXPECT_LT(PlanMemory(budget - (int64_t{1} << 20), tile, 2).tile_cache, need);
  }
}

}  // namespace
}  // namespace soffit
