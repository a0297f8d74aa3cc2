// `soffit mosaic` against bad input and faults, as issue 7 lists them: a missing image, a
// truncated JPEG, an image of the wrong size, a camera id that does not exist, NaN in a pose,
// an unwritable output folder: each is one clear line naming the file and field, a non-zero
// exit and no output under a final name. Under --on-bad-image=skip the bad image files are left
// out, the mosaic completes, and the report lists them. A kill -9 during rendering followed by
// a rerun resumes from the render's tile journal and gives the same bytes as a run that was
// never interrupted.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "tests/support/cli.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::FileBytes;
using soffit::testing::Quoted;
using soffit::testing::RunSoffit;
using ::testing::HasSubstr;
using ::testing::Not;
using Json = nlohmann::json;

class MosaicFaultsTest : public ::testing::Test {
 protected:
  static fs::path Root() {
    return fs::path(::testing::TempDir()) / ("soffit_mosaic_faults_" + std::to_string(::getpid()));
  }
  static void SetUpTestSuite() {
    fs::remove_all(Root());
    const auto r = RunSoffit("--quiet synth --preset tiny -o " + Quoted(Root() / "survey"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() { fs::remove_all(Root()); }

  // A fresh copy of the tiny survey, whose manifest the test may edit.
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = Root() / name;
    fs::remove_all(dir_);
    fs::copy(Root() / "survey", dir_, fs::copy_options::recursive);
    manifest_ = Json::parse(ReadSmallFile(dir_ / "survey.json").value());
  }
  std::string Save() {
    std::ofstream(dir_ / "survey.json") << manifest_.dump(1);
    return Quoted(dir_ / "survey.json");
  }
  fs::path Image(int i) const {
    return dir_ / manifest_["images"][i]["path"].get<std::string>();
  }
  soffit::testing::CliResult Mosaic(const std::string& extra = "") {
    return RunSoffit("--quiet mosaic " + Save() + " -o " + Quoted(dir_ / "out") +
                     " --memory 512MiB --format tiff --cracks off " + extra);
  }
  // A failed run: exit code 2, one line, naming `field`, and no mosaic written.
  void ExpectCleanFailure(const soffit::testing::CliResult& r, const std::string& field,
                          const std::string& why) {
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_THAT(r.err, HasSubstr(field));
    EXPECT_THAT(r.err, HasSubstr(why));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "out" / "mosaic.tif"));
  }

  fs::path dir_;
  Json manifest_;
};

TEST_F(MosaicFaultsTest, MissingImage) {
  fs::remove(Image(3));
  ExpectCleanFailure(Mosaic(), "images[3].path", "image file does not exist");
}

TEST_F(MosaicFaultsTest, TruncatedJpeg) {
  const fs::path f = Image(5);
  fs::resize_file(f, fs::file_size(f) * 4 / 10);
  ExpectCleanFailure(Mosaic(), "images[5].path", "truncated JPEG");
}

TEST_F(MosaicFaultsTest, WrongImageSize) {
  {
    std::ofstream out(dir_ / "images" / "small.pgm", std::ios::binary);
    out << "P5\n64 48\n255\n" << std::string(64 * 48, 'x');
  }
  manifest_["images"][2]["path"] = "images/small.pgm";
  ExpectCleanFailure(Mosaic(), "images[2].path", "is 64x48 but camera");
}

TEST_F(MosaicFaultsTest, UnknownCamera) {
  manifest_["images"][1]["camera"] = "c9";
  ExpectCleanFailure(Mosaic(), "images[1].camera", "unknown camera id");
}

TEST_F(MosaicFaultsTest, NanInPose) {
  manifest_["images"][4]["pose"]["position"][1] = "NaN";
  ExpectCleanFailure(Mosaic(), "images[4].pose.position[1]", "expected a finite number, got NaN");
}

TEST_F(MosaicFaultsTest, UnwritableOutput) {
  const auto r = RunSoffit("--quiet mosaic " + Save() + " -o /proc/soffit-out --cracks off");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("/proc/soffit-out"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST_F(MosaicFaultsTest, SkipBadImagesCompletesAndListsThem) {
  fs::remove(Image(3));
  const fs::path truncated = Image(6);
  fs::resize_file(truncated, fs::file_size(truncated) / 2);
  const auto r = Mosaic("--on-bad-image=skip");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ / "out" / "mosaic.tif"));
  const Json report = Json::parse(ReadSmallFile(dir_ / "out" / "report.json").value());
  EXPECT_EQ(report["images"]["skipped"], 2);
  EXPECT_EQ(report["images"]["total"], 14);
  std::string listed;
  for (const Json& im : report["images"]["left_out"]) listed += im["path"].dump() + im["reason"].dump();
  EXPECT_THAT(listed, HasSubstr(manifest_["images"][3]["path"].get<std::string>()));
  EXPECT_THAT(listed, HasSubstr(manifest_["images"][6]["path"].get<std::string>()));
  EXPECT_THAT(listed, HasSubstr("truncated JPEG"));
  EXPECT_THAT(FileBytes(dir_ / "out" / "report.html"), HasSubstr("truncated JPEG"));
}

// kill -9 while the render runs, then the same command again: the rerun reuses the alignment,
// redoes the render, and its outputs (mosaic and crack layers) are byte-identical to an
// uninterrupted run's, and the tiles journalled before the kill are not rendered again.
// Nothing half-written is left under a final name after the kill.
TEST_F(MosaicFaultsTest, KillDuringRenderThenResumeIsIdentical) {
  const std::string args = " --memory 512MiB --compression deflate --format tiff,dzi";
  const std::string survey = Save();
  auto r = RunSoffit("--quiet mosaic " + survey + " -o " + Quoted(dir_ / "clean") + args);
  ASSERT_EQ(r.exit_code, 0) << r.err;

  // Started through the shell in the background, its progress on stderr in a file.
  const fs::path log = dir_ / "killed.log";
  const fs::path pid_file = dir_ / "killed.pid";
  const std::string command = "(" + std::string(SOFFIT_CLI) + " mosaic " + survey + " -o " +
                              Quoted(dir_ / "killed") + args + " >/dev/null 2>" + Quoted(log) +
                              " & echo $! >" + Quoted(pid_file) + ")";
  ASSERT_EQ(std::system(command.c_str()), 0);
  pid_t pid = 0;
  bool killed_in_render = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (pid == 0) {
      const std::string text = FileBytes(pid_file);
      if (!text.empty() && text.back() == '\n') pid = std::stoi(text);
      continue;
    }
    const std::string progress = FileBytes(log);
    if (progress.find("mosaic: render done") != std::string::npos) break;  // too late
    // Killed once the render has journalled some tiles, so the rerun has something to resume.
    std::error_code ec;
    const auto journalled = fs::file_size(dir_ / "killed" / "mosaic.render-journal", ec);
    if (!ec && journalled > 64 * 1024) {
      ::kill(pid, SIGKILL);
      killed_in_render = true;
      break;
    }
  }
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(killed_in_render) << "the render finished before it could be killed:\n"
                                << FileBytes(log);
  // Reap it (it is the shell's child, not ours: wait until it is gone).
  while (::kill(pid, 0) == 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_FALSE(fs::exists(dir_ / "killed" / "mosaic.tif"));
  EXPECT_FALSE(fs::exists(dir_ / "killed" / "mosaic.dzi"));

  r = RunSoffit("mosaic " + survey + " -o " + Quoted(dir_ / "killed") + args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("align reused"));
  EXPECT_THAT(r.err, HasSubstr("render done"));
  EXPECT_THAT(r.err, HasSubstr("tiles from the journal"));
  EXPECT_FALSE(fs::exists(dir_ / "killed" / "mosaic.render-journal"));  // removed when done
  for (const char* f : {"mosaic.tif", "mosaic.dzi", "mosaic_files/0/0_0.jpeg",
                        "cracks/cracks_mask.tif", "cracks/crack_density.tif",
                        "cracks/crack_stats.csv"}) {
    ASSERT_TRUE(fs::exists(dir_ / "clean" / f)) << f;
    EXPECT_EQ(FileBytes(dir_ / "killed" / f), FileBytes(dir_ / "clean" / f)) << f;
  }
  // No temporary left behind by the killed run in the final folder.
  for (const auto& e : fs::directory_iterator(dir_ / "killed")) {
    EXPECT_THAT(e.path().filename().string(), Not(HasSubstr(".tmp"))) << e.path();
  }
}

}  // namespace
}  // namespace soffit
