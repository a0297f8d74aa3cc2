// `soffit info` as a user meets it: a good survey, broken ones, exit codes and messages.
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/cli.h"

namespace soffit {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using soffit::testing::RunSoffit;
using Json = nlohmann::json;

class InfoCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) / "soffit_info_command_test";
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_ / "images");
    manifest_ = {{"format", "soffit-survey"},
                 {"version", 1},
                 {"cameras",
                  {{{"id", "c0"}, {"width", 64}, {"height", 48}, {"fx", 80.0}, {"fy", 80.0},
                    {"cx", 31.5}, {"cy", 23.5}}}},
                 {"images", Json::array()},
                 {"surface",
                  {{"planes",
                    {{{"origin", {0.0, 0.0, 1.0}},
                      {"u_axis", {1.0, 0.0, 0.0}},
                      {"v_axis", {0.0, 1.0, 0.0}},
                      {"extent", {{"u", {-0.5, 1.5}}, {"v", {-0.5, 0.5}}}}}}}}},
                 {"output", {{"gsd_mm", 1.0}}}};
    for (int i = 0; i < 4; ++i) {
      const std::string name = "images/f" + std::to_string(i) + ".pgm";
      WritePgm(name, 64, 48);
      manifest_["images"].push_back(
          {{"path", name},
           {"camera", "c0"},
           {"strip", 0},
           {"order", i},
           {"pose", {{"position", {0.25 * i, 0.0, 0.0}}, {"rpy_deg", {0.0, 0.0, 0.0}}}}});
    }
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void WritePgm(const std::string& name, int w, int h) {
    std::ofstream out(dir_ / name, std::ios::binary);
    out << "P5\n" << w << " " << h << "\n255\n" << std::string(static_cast<size_t>(w) * h, 'x');
  }
  std::string Save() {
    std::ofstream(dir_ / "survey.json") << manifest_.dump(1);
    return (dir_ / "survey.json").string();
  }

  std::filesystem::path dir_;
  Json manifest_;
};

TEST_F(InfoCommandTest, SummarisesAGoodSurvey) {
  const auto r = RunSoffit("info " + Save());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("images   4"));
  EXPECT_THAT(r.out, HasSubstr("canvas   2000 x 1000 px = 0.002 gigapixels"));
  EXPECT_THAT(r.out, HasSubstr("checked  4 image files"));
  EXPECT_EQ(r.err, "");
}

TEST_F(InfoCommandTest, PrintsJson) {
  const auto r = RunSoffit("info --json " + Save());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = Json::parse(r.out);
  EXPECT_EQ(j["images"], 4);
  EXPECT_EQ(j["canvas"]["width"], 2000);
  EXPECT_EQ(j["canvas"]["height"], 1000);
  EXPECT_TRUE(j["has_poses"].get<bool>());
  EXPECT_EQ(j["strips"].size(), 1u);
}

TEST_F(InfoCommandTest, BadFieldIsOneLineAndExitCodeTwo) {
  manifest_["images"][2]["camera"] = "c9";
  const auto r = RunSoffit("info " + Save());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "soffit: " + (dir_ / "survey.json").string() +
                       ": images[2].camera: unknown camera id \"c9\"\n");
  EXPECT_EQ(r.out, "");
}

TEST_F(InfoCommandTest, MissingImageFailsByDefaultAndIsSkippedOnRequest) {
  std::filesystem::remove(dir_ / "images/f1.pgm");
  const std::string manifest = Save();
  const auto failed = RunSoffit("info " + manifest);
  EXPECT_EQ(failed.exit_code, 2);
  EXPECT_THAT(failed.err, HasSubstr("images[1].path: "));
  EXPECT_THAT(failed.err, HasSubstr("f1.pgm: image file does not exist"));
  EXPECT_THAT(failed.err, Not(HasSubstr("\n\n")));

  const auto skipped = RunSoffit("info --on-bad-image=skip " + manifest);
  EXPECT_EQ(skipped.exit_code, 0) << skipped.err;
  EXPECT_THAT(skipped.out, HasSubstr("images   3"));
  EXPECT_THAT(skipped.out, HasSubstr("skipped  1 bad image(s)"));
}

TEST_F(InfoCommandTest, WrongSizeAndCorruptImages) {
  WritePgm("images/f3.pgm", 32, 48);
  auto r = RunSoffit("info " + Save());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("images[3].path: images/f3.pgm is 32x48 but camera \"c0\" is 64x48"));

  std::ofstream(dir_ / "images/f0.pgm") << "this is not an image";
  r = RunSoffit("info " + Save());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("images[0].path: "));
  EXPECT_THAT(r.err, HasSubstr("cannot read image"));
}

TEST_F(InfoCommandTest, BrokenJsonAndMissingManifest) {
  std::ofstream(dir_ / "survey.json") << "{\"format\": \"soffit-survey\", ";
  auto r = RunSoffit("info " + (dir_ / "survey.json").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("survey.json: not valid JSON"));

  r = RunSoffit("info " + (dir_ / "nothing.json").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("nothing.json: no such file"));
}

TEST_F(InfoCommandTest, NanInPose) {
  manifest_["images"][1]["pose"]["position"][0] = "NaN";
  const auto r = RunSoffit("info " + Save());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("images[1].pose.position[0]: expected a finite number, got NaN"));
}

TEST_F(InfoCommandTest, FolderForm) {
  const auto r = RunSoffit("info " + (dir_ / "images").string() + " --strips 2");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("strips   2"));
  EXPECT_THAT(r.out, HasSubstr("no poses"));
}

TEST(SoffitCommand, VersionAndUsageErrors) {
  auto r = RunSoffit("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("soffit 0."));
  r = RunSoffit("info");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("SURVEY is required"));
  r = RunSoffit("frobnicate");
  EXPECT_EQ(r.exit_code, 2);
}

}  // namespace
}  // namespace soffit
