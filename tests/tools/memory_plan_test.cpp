#include "tools/memory_plan.h"

#include "tools/align_job.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "tests/support/cli.h"
#include "tools/command_util.h"

namespace soffit {
namespace {

TEST(MemoryPlan, PartsFitTheBudget) {
  for (const int64_t overhead : {kFixedOverheadBytes, kCoreOverheadBytes}) {
    for (int64_t mib : {256, 512, 1024, 4096}) {
      const int64_t budget = mib << 20;
      const MemoryPlan p = PlanMemory(budget, 256 * 256 * 3, 2, overhead);
      EXPECT_LE(overhead + p.scratch + p.image_cache + p.tile_cache, budget) << mib;
      EXPECT_GT(p.tile_cache, p.image_cache);
    }
  }
  // Without the codec module's fixed cost the caches get what it would have taken.
  EXPECT_GT(PlanMemory(256 << 20, 256 * 256 * 3, 2, kCoreOverheadBytes).tile_cache,
            PlanMemory(256 << 20, 256 * 256 * 3, 2).tile_cache);
}

TEST(MemoryPlan, MinimumBudgetIsTheSmallestThatGivesTheTileCache) {
  for (const int64_t overhead : {kFixedOverheadBytes, kCoreOverheadBytes}) {
    for (int64_t need : {int64_t{32} << 20, int64_t{100} << 20, int64_t{1} << 30}) {
      const int64_t tile = 128 * 128 * 3;
      const int64_t budget = MinimumBudget(need, tile, 2, overhead);
      EXPECT_GE(PlanMemory(budget, tile, 2, overhead).tile_cache, need);
      EXPECT_LT(PlanMemory(budget - (int64_t{1} << 20), tile, 2, overhead).tile_cache, need);
    }
  }
}

}  // namespace
}  // namespace soffit

namespace soffit {
namespace {

// The large preset's cameras: 3000 x 2000 with distortion.
Survey TwoDistortedCameras() {
  Survey s;
  for (int i = 0; i < 2; ++i) {
    Camera c;
    c.width = 3000, c.height = 2000, c.fx = c.fy = 2400, c.k1 = -0.08;
    s.cameras.push_back(c);
  }
  return s;
}

// The libraries' read-only mappings are advised, the process's resident set is measured, and
// the code paged out runs again (it faults back in from the file).
TEST(MemoryPlan, HandsBackIdlePagesAndKeepsRunning) {
  const int64_t before = ResidentBytes();
  EXPECT_GT(before, 0);
  EXPECT_GT(HandBackIdleMemory(), int64_t{1} << 20);
  EXPECT_GT(ResidentBytes(), 0);
  const MemoryPlan p = PlanMemory(int64_t{512} << 20, 256 * 256 * 4, 2);
  EXPECT_EQ(p.total, int64_t{512} << 20);
  EXPECT_GT(p.tile_cache, 0);
}

TEST(MatchMemoryPlan, PartsFitTheBudgetAndThreadsGoBeforePyramids) {
  const Survey s = TwoDistortedCameras();
  for (int64_t mib : {384, 512, 1024, 4096}) {
    const int64_t budget = mib << 20;
    const MatchMemoryPlan p = PlanMatchMemory(s, budget, 2, 24, 0).value();
    EXPECT_LE(p.fixed_bytes + p.threads * p.loader_bytes + p.max_pyramids * p.pyramid_bytes,
              budget)
        << mib;
    EXPECT_LE(p.max_pyramids, 24);
    EXPECT_GE(p.max_pyramids, 2);
    // Two threads are kept only while they leave room for 16 pyramids.
    if (p.threads == 2) {
      EXPECT_GE(p.max_pyramids, 16) << mib;
    }
  }
  EXPECT_EQ(PlanMatchMemory(s, int64_t{4} << 30, 2, 24, 0).value().max_pyramids, 24);
  EXPECT_EQ(PlanMatchMemory(s, int64_t{4} << 30, 2, 24, 0).value().threads, 2);
  EXPECT_EQ(PlanMatchMemory(s, int64_t{512} << 20, 2, 24, 0).value().threads, 1);
}

TEST(MatchMemoryPlan, WhatTheJobHoldsBesideTheMatcherComesOutOfThePyramids) {
  const Survey s = TwoDistortedCameras();
  const int64_t budget = int64_t{512} << 20;
  // The large preset's 7,982 planned pairs with up to 300 points each.
  const int64_t held = MatchResultBytes(7982, 300);
  EXPECT_GE(held, 7982 * 300 * int64_t{sizeof(PointPair)});
  const MatchMemoryPlan without = PlanMatchMemory(s, budget, 2, 24, 0).value();
  const MatchMemoryPlan with = PlanMatchMemory(s, budget, 2, 24, held).value();
  EXPECT_LT(with.max_pyramids, without.max_pyramids);
  EXPECT_LE(with.fixed_bytes + with.threads * with.loader_bytes +
                with.max_pyramids * with.pyramid_bytes,
            budget);
  EXPECT_GE(with.fixed_bytes, held);
  // Too much held: the error says so rather than planning past the budget.
  const Result<MatchMemoryPlan> full = PlanMatchMemory(s, budget, 2, 24, budget / 2);
  ASSERT_FALSE(full.ok());
  EXPECT_NE(full.status().message().find("give at least"), std::string::npos);
}

TEST(HeldMatchBytes, CountsThePointsEachMatchKeeps) {
  SurveyMatches m;
  m.matches.resize(3);
  m.matches[1].match.pairs.resize(100);
  const int64_t none = HeldMatchBytes(SurveyMatches{});
  EXPECT_EQ(none, 0);
  EXPECT_GE(HeldMatchBytes(m), 100 * int64_t{sizeof(PointPair)} + 3 * int64_t{sizeof(SurveyMatch)});
  EXPECT_LE(HeldMatchBytes(m), MatchResultBytes(3, 100));
  EXPECT_EQ(MatchResultBytes(2, 0), MatchResultBytes(2, 1000));
}

TEST(MatchMemoryPlan, TooSmallABudgetNamesTheOptionAndTheLeastThatFits) {
  const Result<MatchMemoryPlan> p = PlanMatchMemory(TwoDistortedCameras(), 200 << 20, 2, 24, 0);
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("--memory"), std::string::npos);
  EXPECT_NE(p.status().message().find("give at least"), std::string::npos);
}

}  // namespace
}  // namespace soffit

namespace soffit {
namespace {

SurveyMatches SomeMatches(int pairs, int points) {
  SurveyMatches m;
  for (int i = 0; i < pairs; ++i) {
    SurveyMatch s;
    s.match.ok = true;
    s.match.pairs.resize(static_cast<size_t>(points));
    m.matches.push_back(s);
  }
  return m;
}

TEST(PointsPerPairForBudget, FewerPointsForASmallerBudgetAndAClearErrorBelowFour) {
  const SurveyMatches m = SomeMatches(8000, 60);
  EXPECT_EQ(PointsPerPairForBudget(m, int64_t{4} << 30, 60).value(), 60);
  const int at512 = PointsPerPairForBudget(m, int64_t{512} << 20, 60).value();
  EXPECT_LT(at512, 60);
  EXPECT_GE(at512, 4);
  // What it allows fits: overhead + matches held + the problem.
  EXPECT_LE(kFixedOverheadBytes + HeldMatchBytes(m) + 8000 * kSolveBytesPerPair +
                int64_t{at512} * 8000 * kSolveBytesPerPoint,
            int64_t{512} << 20);
  EXPECT_GT(kFixedOverheadBytes + HeldMatchBytes(m) + 8000 * kSolveBytesPerPair +
                int64_t{at512 + 1} * 8000 * kSolveBytesPerPoint,
            int64_t{512} << 20);
  const Result<int> tiny = PointsPerPairForBudget(m, int64_t{160} << 20, 60);
  ASSERT_FALSE(tiny.ok());
  EXPECT_NE(tiny.status().message().find("give at least"), std::string::npos);
  EXPECT_EQ(PointsPerPairForBudget(SurveyMatches{}, int64_t{160} << 20, 60).value(), 60);
}

}  // namespace
}  // namespace soffit

namespace soffit {
namespace {

// The job holds its matches only to solve with them: no match keeps more point pairs than
// --points-per-pair, which is what the memory plans above count on.
TEST(AlignJob, HoldsNoMorePointsPerPairThanTheSolvesRead) {
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("soffit_align_job_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const auto synth = testing::RunSoffit("--quiet synth --preset tiny -o " +
                                        testing::Quoted(dir / "survey"));
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  const std::string manifest = (dir / "survey" / "survey.json").string();
  Survey survey = LoadSurveyInput(manifest, SurveyInputOptions{});
  CheckImagesOrThrow(&survey, SurveyInputOptions{});
  AlignJobOptions options;
  options.threads = 2;
  options.align.max_points_per_pair = 20;
  const AlignJobResult r = RunAlignJob(survey, manifest, options, dir / "store");
  size_t most = 0;
  for (const SurveyMatch& m : r.matches.matches) most = std::max(most, m.match.pairs.size());
  EXPECT_EQ(most, 20u);  // the tiny survey's pairs find hundreds
  int placed = 0;
  for (const AlignedImage& im : r.alignment.images) placed += im.placed;
  EXPECT_EQ(placed, static_cast<int>(survey.images.size()));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace soffit
