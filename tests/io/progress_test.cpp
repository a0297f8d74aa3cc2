#include "io/progress.h"

#include <algorithm>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tbb/parallel_for.h>

namespace soffit {
namespace {

using ::testing::HasSubstr;

TEST(Progress, PlainLinesAreSparseAndEndWithASummary) {
  // ctest's stderr is not a terminal, so this is the plain-line mode.
  ::testing::internal::CaptureStderr();
  {
    Progress p("tiles", 1000, "tiles");
    tbb::parallel_for(0, 1000, [&](int) { p.Advance(); });
    EXPECT_EQ(p.done(), 1000);
  }
  const std::string err = ::testing::internal::GetCapturedStderr();
  const auto lines = std::count(err.begin(), err.end(), '\n');
  EXPECT_GE(lines, 1);
  EXPECT_LE(lines, 12) << err;  // a line per tenth at most, plus the summary
  EXPECT_THAT(err, HasSubstr("tiles: 1000 tiles in "));
}

TEST(Progress, QuietPrintsNothing) {
  Progress::SetQuiet(true);
  ::testing::internal::CaptureStderr();
  {
    Progress p("quiet stage", 10);
    for (int i = 0; i < 10; ++i) p.Advance();
  }
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  Progress::SetQuiet(false);
}

TEST(Progress, TheTotalCanBeSetOnceKnown) {
  Progress::SetQuiet(true);
  Progress p("planned later", 0);
  p.SetTotal(40);
  tbb::parallel_for(0, 40, [&](int) { p.Advance(); });
  EXPECT_EQ(p.total(), 40);
  EXPECT_EQ(p.done(), 40);
  Progress::SetQuiet(false);
}

TEST(Progress, FormatsBytesAndDurations) {
  EXPECT_EQ(FormatBytes(512), "512 B");
  EXPECT_EQ(FormatBytes(1.5 * 1024 * 1024 * 1024), "1.5 GiB");
  EXPECT_EQ(FormatDuration(0.84), "0.8 s");
  EXPECT_EQ(FormatDuration(125), "2 m 05 s");
  EXPECT_EQ(FormatDuration(7260), "2 h 01 m");
}

}  // namespace
}  // namespace soffit
