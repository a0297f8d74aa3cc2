// `soffit mosaic` end to end on the tiny synthetic survey: every output exists and opens, the
// report scores the alignment against the truth under a pixel, and a rerun reuses the
// checkpointed stages and leaves identical pixels.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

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

TEST(MosaicCommandTest, TinySurveyEndToEndAndResume) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("soffit_mosaic_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  auto r = RunSoffit("--quiet synth --preset tiny -o " + Quoted(dir / "survey"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path out = dir / "out";
  r = RunSoffit("--quiet mosaic " + Quoted(dir / "survey" / "survey.json") + " -o " + Quoted(out) +
                " --memory 512MiB --compression deflate");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"alignment.json", "mosaic.tif", "mosaic.dzi", "report.json", "report.html",
                        "checkpoints.json"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  EXPECT_TRUE(fs::is_directory(out / "mosaic_files"));
  const nlohmann::json report = nlohmann::json::parse(ReadSmallFile(out / "report.json").value());
  EXPECT_EQ(report["images"]["placed"], 14);
  ASSERT_TRUE(report.contains("truth"));
  EXPECT_LT(report["truth"]["registration_max_px"].get<double>(), 1.0);
  EXPECT_LT(report["truth"]["absolute_median_px"].get<double>(), 1.0);
  ASSERT_EQ(report["stages"].size(), 3u);
  EXPECT_EQ(report["stages"][2]["name"], "cracks");
  for (const nlohmann::json& stage : report["stages"]) {
    // Measured after each stage, and never above the process's peak by then.
    const int64_t after = stage["resident_after_bytes"].get<int64_t>();
    EXPECT_GT(after, 0) << stage["name"];
    EXPECT_LE(after, stage["peak_rss_bytes"].get<int64_t>()) << stage["name"];
  }
  // The crack stage ran on the mosaic's own pixels: its layers exist and the report has its
  // figures (the tiny survey's synthetic surface has cracks, so some are found).
  for (const char* f : {"cracks/cracks_mask.tif", "cracks/cracks_mask.dzi",
                        "cracks/crack_heatmap.dzi", "cracks/crack_density.tif",
                        "cracks/crack_stats.json", "cracks/cracks_surface.geojson"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  ASSERT_TRUE(report["cracks"].is_object());
  EXPECT_GT(report["cracks"]["crack_blocks"].get<int>(), 0);
  EXPECT_GT(report["cracks"]["crack_length_m"].get<double>(), 0.0);
  EXPECT_TRUE(report["cracks"].contains("density_legend"));
  const std::string viewer = FileBytes(out / "viewer" / "index.html");
  EXPECT_THAT(viewer, HasSubstr("../cracks/cracks_mask_files/"));
  EXPECT_THAT(viewer, HasSubstr("../cracks/crack_heatmap_files/"));
  const std::string mask_before = FileBytes(out / "cracks" / "cracks_mask.tif");

  // The TIFF is there and not empty.
  const std::string tiff_before = FileBytes(out / "mosaic.tif");
  EXPECT_GT(tiff_before.size(), 1000u);

  // A rerun reuses both stages and changes no pixel.
  r = RunSoffit("mosaic " + Quoted(dir / "survey" / "survey.json") + " -o " + Quoted(out) +
                " --memory 512MiB --compression deflate");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("align reused"));
  EXPECT_THAT(r.err, HasSubstr("render reused"));
  EXPECT_THAT(r.err, HasSubstr("cracks reused"));
  EXPECT_EQ(FileBytes(out / "mosaic.tif"), tiff_before);

  // Losing a crack layer redoes the crack stage alone, identically.
  fs::remove(out / "cracks" / "cracks_mask.tif");
  r = RunSoffit("mosaic " + Quoted(dir / "survey" / "survey.json") + " -o " + Quoted(out) +
                " --memory 512MiB --compression deflate");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("render reused"));
  EXPECT_THAT(r.err, HasSubstr("cracks done"));
  EXPECT_EQ(FileBytes(out / "cracks" / "cracks_mask.tif"), mask_before);

  // Losing the mosaic (a crash before its rename) redoes only the render, identically.
  fs::remove(out / "mosaic.tif");
  r = RunSoffit("mosaic " + Quoted(dir / "survey" / "survey.json") + " -o " + Quoted(out) +
                " --memory 512MiB --compression deflate");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("align reused"));
  EXPECT_THAT(r.err, HasSubstr("render done"));
  EXPECT_EQ(FileBytes(out / "mosaic.tif"), tiff_before);

  // An unwritable output folder is one clear line.
  r = RunSoffit("mosaic " + Quoted(dir / "survey" / "survey.json") + " -o /proc/soffit-out");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("/proc/soffit-out"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace soffit
