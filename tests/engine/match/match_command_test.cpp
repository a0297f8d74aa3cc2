// `soffit match A B` as a user meets it: the homography and inlier count, JSON, the store's
// reuse, and one-line errors with exit code 2.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/engine/match/concrete_texture.h"
#include "tests/support/cli.h"

namespace soffit {
namespace {

using soffit::testing::RunSoffit;
using testing::ConcreteTexture;
using ::testing::HasSubstr;
using testing::MakeAFromB;
using testing::RenderImage;
using testing::RmsOverOverlap;
using ::testing::StartsWith;
using testing::TextureParams;

void WritePgm(const std::filesystem::path& path, const GrayImage& image) {
  std::ofstream out(path, std::ios::binary);
  out << "P5\n" << image.width() << " " << image.height() << "\n255\n";
  out.write(reinterpret_cast<const char*>(image.data()), image.bytes());
}

class MatchCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::path(::testing::TempDir()) / "soffit_match_command_test";
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    const ConcreteTexture texture{TextureParams{}};
    WritePgm(dir_ / "a.pgm",
             RenderImage(texture, 800, 600, Eigen::Matrix3d::Identity(), {1, 0, 1.5, 1}));
    WritePgm(dir_ / "b.pgm", RenderImage(texture, 800, 600, Truth(), {0.9, 10, 1.5, 2}));
    WritePgm(dir_ / "far.pgm",
             RenderImage(texture, 800, 600, MakeAFromB(0, 1, 4000, 4000), {1, 0, 1.5, 3}));
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }
  static Eigen::Matrix3d Truth() { return MakeAFromB(2.0, 1.0, 300, 25); }
  static std::string P(const std::string& name) { return (dir_ / name).string(); }

  static std::filesystem::path dir_;
};
std::filesystem::path MatchCommandTest::dir_;

TEST_F(MatchCommandTest, PrintsNineNumbersAndTheInlierCount) {
  const auto r = RunSoffit("match " + P("a.pgm") + " " + P("b.pgm"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  std::istringstream lines(r.out);
  std::string word;
  lines >> word;
  ASSERT_EQ(word, "homography") << r.out;
  Eigen::Matrix3d h;
  for (int i = 0; i < 9; ++i) ASSERT_TRUE(lines >> h(i / 3, i % 3)) << r.out;
  int inliers = 0;
  lines >> word >> inliers;
  EXPECT_EQ(word, "inliers");
  EXPECT_GE(inliers, 100);
  EXPECT_LT(RmsOverOverlap(h, Truth(), 800, 600, 800, 600), 0.3);
}

TEST_F(MatchCommandTest, PrintsJson) {
  const auto r = RunSoffit("match --json " + P("a.pgm") + " " + P("b.pgm"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["homography"].size(), 9u);
  Eigen::Matrix3d h;
  for (int i = 0; i < 9; ++i) h(i / 3, i % 3) = j["homography"][i].get<double>();
  EXPECT_LT(RmsOverOverlap(h, Truth(), 800, 600, 800, 600), 0.3);
  EXPECT_GE(j["inliers"].get<int>(), 100);
  EXPECT_GT(j["inlier_ratio"].get<double>(), 0.5);
  EXPECT_EQ(j["seed"], "sift");
  EXPECT_EQ(j["levels"].size(), 3u);
}

TEST_F(MatchCommandTest, StoreIsReusedOnARerun) {
  const std::string store = P("store");
  const auto first =
      RunSoffit("match --json --store " + store + " " + P("a.pgm") + " " + P("b.pgm"));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_FALSE(nlohmann::json::parse(first.out)["reused"].get<bool>());
  int features = 0, matches = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(store)) {
    features += e.path().extension() == ".sfeat";
    matches += e.path().extension() == ".smatch";
  }
  EXPECT_EQ(features, 2);
  EXPECT_EQ(matches, 1);
  const auto again =
      RunSoffit("match --json --store " + store + " " + P("a.pgm") + " " + P("b.pgm"));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const nlohmann::json j = nlohmann::json::parse(again.out);
  EXPECT_TRUE(j["reused"].get<bool>());
  EXPECT_EQ(j["homography"], nlohmann::json::parse(first.out)["homography"]);
}

TEST_F(MatchCommandTest, ErrorsAreOneLineWithExitCodeTwo) {
  auto r = RunSoffit("match " + P("a.pgm") + " " + P("missing.pgm"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "soffit: " + P("missing.pgm") + ": no such file\n");
  EXPECT_EQ(r.out, "");

  std::ofstream(dir_ / "junk.jpg") << "not a jpeg";
  r = RunSoffit("match " + P("junk.jpg") + " " + P("b.pgm"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, StartsWith("soffit: " + P("junk.jpg") + ": cannot read image"));

  r = RunSoffit("match " + P("a.pgm") + " " + P("far.pgm"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, StartsWith("soffit: " + P("a.pgm") + ": no overlap found with "));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

  r = RunSoffit("match " + P("a.pgm"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("B is required"));

  r = RunSoffit("match --predicted 1,0,0 " + P("a.pgm") + " " + P("b.pgm"));
  EXPECT_EQ(r.exit_code, 2);
}

TEST_F(MatchCommandTest, PredictedHomographyIsAccepted) {
  const auto r =
      RunSoffit("match --json --predicted 1,0,305,0,1,20,0,0,1 " + P("a.pgm") + " " + P("b.pgm"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // SIFT works on this pair, so it seeds; the prediction is the fallback only.
  EXPECT_EQ(nlohmann::json::parse(r.out)["seed"], "sift");
}

}  // namespace
}  // namespace soffit
