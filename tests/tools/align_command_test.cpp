// `soffit align` end to end on a tiny synthetic survey: matched, solved and scored by
// `soffit evaluate` against the truth; the store reused by a rerun; frame selection; the
// folder form; bad input.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/align/alignment_json.h"
#include "tests/support/cli.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::Quoted;
using soffit::testing::RunSoffit;
using ::testing::HasSubstr;
using Json = nlohmann::json;

class AlignCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::path(::testing::TempDir()) / ("soffit_align_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    const auto r = RunSoffit("--quiet synth --preset tiny --bevels 2 -o " + Quoted(dir_ / "survey"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static Json Evaluate(const fs::path& alignment) {
    const auto r = RunSoffit("evaluate --json --truth " + Quoted(dir_ / "survey") + " " +
                             Quoted(alignment));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return Json::parse(r.out);
  }

  static fs::path dir_;
};

fs::path AlignCommandTest::dir_;

TEST_F(AlignCommandTest, AlignsTheTinySurveyToASmallFractionOfAPixel) {
  const fs::path out = dir_ / "a" / "alignment.json";
  const auto r = RunSoffit("align " + Quoted(dir_ / "survey" / "survey.json") + " -o " +
                           Quoted(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("alignment.json"));
  EXPECT_THAT(r.err, HasSubstr("placed 14 of 14 images"));
  EXPECT_TRUE(fs::is_directory(dir_ / "a" / "alignment.store"));

  const Alignment a = LoadAlignment(out).value();
  EXPECT_TRUE(a.posed);
  EXPECT_EQ(a.levels, (std::vector<std::string>{"group", "strip", "plane", "global"}));
  EXPECT_GT(a.loop_closures, 0);

  const Json e = Evaluate(out);
  EXPECT_EQ(e["images"]["placed"], 14);
  EXPECT_LT(e["registration"]["median_px"].get<double>(), 0.1);
  EXPECT_LT(e["registration"]["max_px"].get<double>(), 1.0);

  // A rerun matches nothing again.
  const auto again = RunSoffit("align " + Quoted(dir_ / "survey" / "survey.json") + " -o " +
                               Quoted(out));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(again.err, ::testing::MatchesRegex("(.|\n)*\\(([1-9][0-9]*) reused from the store(.|\n)*"));
}

TEST_F(AlignCommandTest, ChainOnlyAndSelectionRun) {
  const fs::path chain = dir_ / "chain.json";
  auto r = RunSoffit("align " + Quoted(dir_ / "survey" / "survey.json") + " --align-levels chain -o " +
                     Quoted(chain) + " --store " + Quoted(dir_ / "store"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(LoadAlignment(chain).value().levels,
            (std::vector<std::string>{"chain", "strip", "plane"}));

  const fs::path selected = dir_ / "selected.json";
  r = RunSoffit("align " + Quoted(dir_ / "survey" / "survey.json") + " --select -o " +
                Quoted(selected) + " --store " + Quoted(dir_ / "store"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Alignment a = LoadAlignment(selected).value();
  ASSERT_EQ(a.images.size(), 14u);  // every image reported, the dropped ones unplaced
  int deselected = 0;
  for (const AlignedImage& im : a.images) {
    if (!im.placed) {
      EXPECT_THAT(im.reason, HasSubstr("frame selection"));
      ++deselected;
    }
  }
  EXPECT_GT(deselected, 0);  // the tiny survey has a blurred and a near-duplicate instant
  const Json e = Evaluate(selected);
  EXPECT_LT(e["registration"]["median_px"].get<double>(), 0.1);
}

TEST_F(AlignCommandTest, BadInputIsOneLineAndExitTwo) {
  auto r = RunSoffit("align " + Quoted(dir_ / "nope.json") + " -o " + Quoted(dir_ / "x.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("nope.json"));
  r = RunSoffit("align " + Quoted(dir_ / "survey" / "survey.json") +
                " --align-levels group,sideways -o " + Quoted(dir_ / "x.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--align-levels: unknown level 'sideways'"));
  EXPECT_FALSE(fs::exists(dir_ / "x.json"));
}

}  // namespace
}  // namespace soffit
