// `soffit render` end to end on a tiny synthetic survey aligned by its truth: the canvas is
// the same for any tile size and thread count, matches the true texture, stays within its
// memory budget (also far below the canvas size), leaves no-data tiles transparent, stores and
// reuses its photometric model, and reports errors as one line naming the file or field.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "engine/align/alignment_json.h"
#include "engine/render/footprint_index.h"
#include "engine/render/srgb_transfer.h"
#include "io/progress.h"
#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/render/render_job.h"
#include "tools/synth/image_file_writer.h"
#include "tools/synth/synth_canvas_render.h"
#include "tools/synth/synth_truth.h"
#include "tools/synth/truth_alignment.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::Quoted;
using soffit::testing::RunSoffit;
using Json = nlohmann::json;

Json ReadJson(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return Json::parse(s.str());
}

int MaxDifference(const Raster8& a, const Raster8& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.channels, b.channels);
  if (a.pixels.size() != b.pixels.size()) return 256;
  int worst = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) {
    worst = std::max(worst, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
  }
  return worst;
}

class RenderCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::path(::testing::TempDir()) /
            ("soffit_render_command_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    survey_ = root_ / "survey";
    const auto r = RunSoffit("-q synth --preset tiny -o " + Quoted(survey_));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    truth_ = new SynthTruth(LoadSynthTruth(survey_).value());
    alignment_ = root_ / "alignment.json";
    ASSERT_TRUE(SaveAlignment(AlignmentFromTruth(*truth_), alignment_).ok());
  }
  static void TearDownTestSuite() {
    delete truth_;
    fs::remove_all(root_);
  }

  // Renders to root_/name with lossless TIFF tiles; returns the CLI result.
  static soffit::testing::CliResult Render(const std::string& name, const std::string& extra,
                                           const fs::path& alignment = alignment_) {
    return RunSoffit("-q render " + Quoted(survey_ / "survey.json") + " " + Quoted(alignment) +
                     " -o " + Quoted(root_ / name) + " --format tiff --compression zstd " + extra);
  }

  // The job's options as the tests that call RunRenderJob directly start from: a zstd TIFF
  // on two threads, quiet.
  static RenderJobOptions TiffJob() {
    Progress::SetQuiet(true);
    RenderJobOptions o;
    o.out.formats = "tiff";
    o.out.compression = "zstd";
    o.threads = 2;
    return o;
  }
  static fs::path root_;
  static fs::path survey_;
  static fs::path alignment_;
  static SynthTruth* truth_;
};

fs::path RenderCommandTest::root_;
fs::path RenderCommandTest::survey_;
fs::path RenderCommandTest::alignment_;
SynthTruth* RenderCommandTest::truth_ = nullptr;

TEST_F(RenderCommandTest, TileSizeAndThreadsDoNotChangeTheCanvas) {
  const auto a = Render("t256", "--tile-size 256 --threads 1");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  // 1024-pixel tiles with the multi-band halo need more scratch than the default budget.
  const auto b = Render("t1024", "--tile-size 1024 --threads 2 --memory 3GiB");
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const Raster8 ra = ReadImageFile(root_ / "t256.tif").value();
  const Raster8 rb = ReadImageFile(root_ / "t1024.tif").value();
  ASSERT_EQ(ra.channels, 4);
  EXPECT_EQ(ra.width, truth_->canvas.width);
  EXPECT_EQ(ra.height, truth_->canvas.height);
  const int diff = MaxDifference(ra, rb);
  std::printf(
      "render: 256-pixel tiles on 1 thread vs 1024-pixel tiles on 2 threads: max difference "
      "%d grey levels\n",
      diff);
  EXPECT_LE(diff, 1);
}

TEST_F(RenderCommandTest, GraphCutSeamsDoNotDependOnTileSizeOrThreads) {
  const auto a = Render("g256", "--seams graphcut --tile-size 256 --threads 1");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const auto b = Render("g1024", "--seams graphcut --tile-size 1024 --threads 2 --memory 3GiB");
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const Json seams = ReadJson(root_ / "g256.render.json")["seams"];
  EXPECT_EQ(seams["rule"], "graphcut");
  EXPECT_EQ(seams["scale"], 8);  // from the 148-pixel overlap
  EXPECT_GT(seams["pairs_cut"].get<int>(), 10);
  EXPECT_GT(seams["relabels"].get<int64_t>(), 0);
  EXPECT_GT(ReadJson(root_ / "g256.render.json")["memory"]["seam_labels"].get<int64_t>(), 0);
  const int diff = MaxDifference(ReadImageFile(root_ / "g256.tif").value(),
                                 ReadImageFile(root_ / "g1024.tif").value());
  std::printf("render --seams graphcut: 256-pixel tiles on 1 thread vs 1024 on 2: max difference "
              "%d grey levels\n",
              diff);
  EXPECT_LE(diff, 1);
}

TEST_F(RenderCommandTest, TheCanvasMatchesTheTrueTexture) {
  const auto r = Render("psnr", "--tile-size 512 --interpolation bicubic");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Raster8 canvas = ReadImageFile(root_ / "psnr.tif").value();
  const Raster8 truth = RenderTrueTexture(*truth_->scene.surface, truth_->canvas,
                                          {0, 0, canvas.width, canvas.height});
  // Raw, and after the one per-channel gain a mosaic cannot know (the survey's mean exposure
  // and white balance, which the photometric gauge keeps).
  double scale[3];
  for (int c = 0; c < 3; ++c) {
    double st = 0, ss = 0;
    for (size_t p = 0; p < truth.pixels.size() / 3; ++p) {
      if (canvas.pixels[p * 4 + 3] != 255) continue;
      const double s = SrgbDecode(canvas.pixels[p * 4 + c] / 255.0);
      st += s * SrgbDecode(truth.pixels[p * 3 + c] / 255.0);
      ss += s * s;
    }
    scale[c] = st / ss;
  }
  double se_raw = 0, se_fit = 0;
  int64_t n = 0;
  for (size_t p = 0; p < truth.pixels.size() / 3; ++p) {
    if (canvas.pixels[p * 4 + 3] != 255) continue;
    for (int c = 0; c < 3; ++c) {
      const double t = truth.pixels[p * 3 + c];
      const double raw = canvas.pixels[p * 4 + c];
      const double fit = 255 * SrgbEncode(SrgbDecode(raw / 255.0) * scale[c]);
      se_raw += (raw - t) * (raw - t);
      se_fit += (fit - t) * (fit - t);
      ++n;
    }
  }
  const double psnr_raw = 10 * std::log10(255.0 * 255 / (se_raw / n));
  const double psnr_fit = 10 * std::log10(255.0 * 255 / (se_fit / n));
  std::printf(
      "render: PSNR against the true texture %.2f dB (%.2f dB after one gain per channel: "
      "%.4f %.4f %.4f) over %lld covered pixels\n",
      psnr_raw, psnr_fit, scale[0], scale[1], scale[2], static_cast<long long>(n / 3));
  EXPECT_GT(psnr_fit, 30.0);
  EXPECT_GT(psnr_raw, 28.0);
  EXPECT_GT(n / 3, int64_t{canvas.width} * canvas.height / 2);
}

TEST_F(RenderCommandTest, ThePhotometricModelIsStoredAndReused) {
  const auto first = Render("reuse", "");
  ASSERT_EQ(first.exit_code, 0) << first.err;
  ASSERT_TRUE(fs::exists(root_ / "reuse.photometric.json"));
  EXPECT_EQ(ReadJson(root_ / "reuse.render.json")["photometric"]["mode"], "estimated");
  const auto second = Render("reuse", "");
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_EQ(ReadJson(root_ / "reuse.render.json")["photometric"]["mode"], "reused");
  const auto forced = Render("reuse", "--photometric estimate");
  ASSERT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_EQ(ReadJson(root_ / "reuse.render.json")["photometric"]["mode"], "estimated");
  // Another alignment is another model.
  Alignment moved = AlignmentFromTruth(*truth_);
  moved.images[0].canvas_from_image(0, 2) += 0.25;
  ASSERT_TRUE(SaveAlignment(moved, root_ / "moved.json").ok());
  const auto other = Render("reuse", "", root_ / "moved.json");
  ASSERT_EQ(other.exit_code, 0) << other.err;
  EXPECT_EQ(ReadJson(root_ / "reuse.render.json")["photometric"]["mode"], "estimated");
  const auto off = Render("reuse", "--photometric off");
  ASSERT_EQ(off.exit_code, 0) << off.err;
  EXPECT_EQ(ReadJson(root_ / "reuse.render.json")["photometric"]["mode"], "off");
}

// In `soffit mosaic` the render runs beside what the align stage left resident: that comes off
// its caches, never off what the pixels depend on (the threads, the photometric point cap),
// so a render resumed in a fresh process gives the same pixels.
TEST_F(RenderCommandTest, MemoryCarriedFromAnEarlierStageShrinksTheCachesNotThePixels) {
  const Survey survey = LoadSurvey(survey_ / "survey.json").value();
  const Alignment alignment = AlignmentFromTruth(*truth_);
  RenderJobOptions o = TiffJob();
  o.memory_budget = int64_t{512} << 20;
  o.photometric_options.max_points = 0;  // capped from the budget
  o.output = root_ / "alone";
  const RenderJobReport alone = RunRenderJob(survey, alignment, o).value();
  o.output = root_ / "carried";
  o.carried_bytes = int64_t{96} << 20;
  const RenderJobReport carried = RunRenderJob(survey, alignment, o).value();
  const int64_t caches_alone = alone.plan.base.image_cache + alone.plan.base.tile_cache;
  const int64_t caches_carried = carried.plan.base.image_cache + carried.plan.base.tile_cache;
  EXPECT_LE(caches_carried, caches_alone - (int64_t{64} << 20));
  EXPECT_EQ(carried.threads, alone.threads);
  EXPECT_EQ(carried.photometric_summary.points, alone.photometric_summary.points);
  EXPECT_EQ(MaxDifference(ReadImageFile(root_ / "alone.tif").value(),
                          ReadImageFile(root_ / "carried.tif").value()),
            0);
}

TEST_F(RenderCommandTest, CachesFarBelowTheCanvasSizeHoldTheirBudgets) {
  const Survey survey = LoadSurvey(survey_ / "survey.json").value();
  const Alignment alignment = AlignmentFromTruth(*truth_);
  RenderJobOptions o = TiffJob();
  o.out.tile_size = 128;
  o.output = root_ / "roomy";
  const RenderJobReport roomy = RunRenderJob(survey, alignment, o).value();
  o.output = root_ / "tight";
  o.tile_cache_bytes = int64_t{1} << 20;
  o.image_cache_bytes = int64_t{10} << 20;  // OpenImageIO's floor
  const RenderJobReport tight = RunRenderJob(survey, alignment, o).value();

  const int64_t canvas_bytes = truth_->canvas.width * truth_->canvas.height * 4;
  const int64_t sources = static_cast<int64_t>(truth_->images.size()) * 640 * 480 * 3;
  const int64_t tile_bytes = int64_t{128} * 128 * 4;
  std::printf(
      "render: canvas %.1f MiB, sources %.1f MiB; tile cache peak %.2f MiB of %.2f MiB "
      "(%lld overshoots, %.1f MiB spilled), image cache peak %.1f MiB of %.1f MiB\n",
      canvas_bytes / 1048576.0, sources / 1048576.0, tight.tile_cache.peak_bytes / 1048576.0,
      tight.tile_cache.budget_bytes / 1048576.0,
      static_cast<long long>(tight.tile_cache.overshoots),
      tight.tile_cache.bytes_spilled / 1048576.0, tight.image_cache_peak / 1048576.0,
      tight.image_cache_budget / 1048576.0);
  EXPECT_GT(canvas_bytes, 6 * tight.tile_cache.budget_bytes);
  EXPECT_GT(sources, tight.image_cache_budget);
  // The tile cache's promise: bytes held <= budget + the tiles pinned at that moment (a
  // reduction pins 5 and a writer's read 1, per thread).
  EXPECT_LE(tight.tile_cache.peak_bytes, tight.tile_cache.budget_bytes + 2 * 6 * tile_bytes);
  EXPECT_GT(tight.tile_cache.bytes_spilled, 0) << "the tight run should have had to spill";
  // OpenImageIO's: within its budget, plus the tiles being read by each thread (one band of
  // 256 rows of a 640-pixel-wide RGB image).
  EXPECT_LE(tight.image_cache_peak, tight.image_cache_budget + 2 * 640 * 256 * 3);
  EXPECT_EQ(tight.tiles, roomy.tiles);
  // And the pixels do not depend on the budget.
  EXPECT_EQ(MaxDifference(ReadImageFile(root_ / "roomy.tif").value(),
                          ReadImageFile(root_ / "tight.tif").value()),
            0);
}

TEST_F(RenderCommandTest, PeakMemoryStaysWithinTheMemoryOption) {
  const auto r = Render("budget", "--memory 512MiB --threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json m = ReadJson(root_ / "budget.render.json")["memory"];
  std::printf(
      "render --memory 512MiB (minimum %.1f MiB): peak RSS %.1f MiB, image cache peak %.1f "
      "of %.1f MiB, tile cache peak %.1f of %.1f MiB, render scratch %.1f MiB\n",
      m["minimum_budget"].get<double>() / 1048576, m["peak_rss"].get<double>() / 1048576,
      m["image_cache_peak"].get<double>() / 1048576,
      m["image_cache_budget"].get<double>() / 1048576, m["tile_cache_peak"].get<double>() / 1048576,
      m["tile_cache_budget"].get<double>() / 1048576, m["render_scratch"].get<double>() / 1048576);
  EXPECT_LE(m["peak_rss"].get<int64_t>(), int64_t{512} << 20);
  EXPECT_LE(m["image_cache_peak"].get<int64_t>(),
            m["image_cache_budget"].get<int64_t>() + 2 * 640 * 256 * 3);
  const auto small = Render("too_small", "--memory 150MiB");
  EXPECT_EQ(small.exit_code, 2);
  EXPECT_NE(small.err.find("--memory: "), std::string::npos) << small.err;
  EXPECT_NE(small.err.find("give at least"), std::string::npos) << small.err;
}

// With the thread count left automatic, a budget that holds the blend scratch of fewer
// threads renders on fewer (same pixels) instead of refusing.
TEST_F(RenderCommandTest, ABudgetForFewerThreadsRendersOnFewer) {
  const auto full = Render("threads_full", "--tile-size 1024 --memory 3GiB");
  ASSERT_EQ(full.exit_code, 0) << full.err;
  const Json report = ReadJson(root_ / "threads_full.render.json");
  const int threads = report["threads"].get<int>();
  if (threads < 2) GTEST_SKIP() << "one core: nothing to fall back from";
  const Json m = report["memory"];
  const int64_t per_thread = m["render_scratch"].get<int64_t>() / threads;
  // Above what threads - 1 need, below what all of them need.
  const int64_t budget = m["minimum_budget"].get<int64_t>() - per_thread / 2;
  const auto fewer = Render("threads_fewer", "--tile-size 1024 --memory " +
                                                 std::to_string(budget >> 20) + "MiB");
  ASSERT_EQ(fewer.exit_code, 0) << fewer.err;
  const Json fr = ReadJson(root_ / "threads_fewer.render.json");
  EXPECT_EQ(fr["threads"].get<int>(), threads - 1);
  const Raster8 a = ReadImageFile(root_ / "threads_full.tif").value();
  const Raster8 b = ReadImageFile(root_ / "threads_fewer.tif").value();
  EXPECT_EQ(MaxDifference(a, b), 0);
  // An explicit --threads is kept, and the budget refused.
  const auto kept = Render("threads_kept", "--tile-size 1024 --threads " +
                                               std::to_string(threads) + " --memory " +
                                               std::to_string(budget >> 20) + "MiB");
  EXPECT_EQ(kept.exit_code, 2);
  EXPECT_NE(kept.err.find("give at least"), std::string::npos) << kept.err;
}

TEST_F(RenderCommandTest, TilesNoImageTouchesAreTransparent) {
  // The canvas grown by 600 pixels on the right, where no image reaches.
  Alignment wide = AlignmentFromTruth(*truth_);
  wide.canvas.width += 600;
  wide.canvas.plane.u_max += 600 * wide.canvas.gsd_m;
  ASSERT_TRUE(SaveAlignment(wide, root_ / "wide.json").ok());
  const auto r = Render("wide", "--tile-size 256", root_ / "wide.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json report = ReadJson(root_ / "wide.render.json");
  const Survey survey = LoadSurvey(survey_ / "survey.json").value();
  const FootprintIndex index = FootprintIndex::Build(wide, survey.cameras).value();
  int64_t empty = 0;
  std::vector<int> near;
  for (int64_t y = 0; y < wide.canvas.height; y += 256) {
    for (int64_t x = 0; x < wide.canvas.width; x += 256) {
      index.Query({x, y, std::min<int64_t>(256, wide.canvas.width - x),
                   std::min<int64_t>(256, wide.canvas.height - y)},
                  &near);
      empty += near.empty();
    }
  }
  EXPECT_GT(empty, 0);
  EXPECT_EQ(report["tiles"]["empty"].get<int64_t>(), empty);
  const Raster8 canvas = ReadImageFile(root_ / "wide.tif").value();
  ASSERT_EQ(canvas.width, wide.canvas.width);
  for (int y = 0; y < canvas.height; y += 7) {
    for (int x = canvas.width - 300; x < canvas.width; x += 5) {
      ASSERT_EQ(canvas.at(x, y, 3), 0) << "pixel " << x << "," << y << " should be no-data";
    }
  }
}

// The folder form (no calibration: its camera has no focal length and no lens) renders
// through the lens its pose-less alignment carries (alignment.json's lenses). Built from the
// truth: its homographies, camera 0's true lens as the folder camera's. It agrees with the
// calibrated render far better than the same alignment with a lens of no distortion (the
// folder camera is both rig cameras, whose lenses differ a little, so not exactly).
TEST_F(RenderCommandTest, TheFolderFormRendersThroughTheAlignmentsLens) {
  {
    std::ofstream csv(root_ / "layout.csv");
    csv << "path,strip,order\n";
    for (const SynthImageTruth& t : truth_->images) {
      csv << t.path << "," << t.strip << "," << 2 * t.order + t.camera << "\n";
    }
  }
  const Camera& c0 = truth_->scene.layout.cameras()[0];
  Alignment folder = AlignmentFromTruth(*truth_);
  folder.posed = false;
  for (AlignedImage& im : folder.images) {
    im.world_from_camera.reset();
    im.world_from_rig.reset();
    im.camera = 0;  // the folder form's one camera for one image size
  }
  folder.lenses = {{0, c0.fx, c0.cx, c0.cy, c0.k1, c0.k2, true}};
  ASSERT_TRUE(SaveAlignment(folder, root_ / "folder.json").ok());
  Alignment no_lens = folder;
  no_lens.lenses[0].k1 = no_lens.lenses[0].k2 = 0;
  ASSERT_TRUE(SaveAlignment(no_lens, root_ / "folder_no_lens.json").ok());
  const auto render_folder = [&](const std::string& name, const fs::path& alignment) {
    return RunSoffit("-q render " + Quoted(survey_) + " --layout " + Quoted(root_ / "layout.csv") +
                     " " + Quoted(alignment) + " -o " + Quoted(root_ / name) +
                     " --format tiff --compression zstd --photometric off");
  };
  auto r = render_folder("folder", root_ / "folder.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = render_folder("folder_no_lens", root_ / "folder_no_lens.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Render("calibrated", "--photometric off");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Raster8 calibrated = ReadImageFile(root_ / "calibrated.tif").value();
  const auto mean_difference = [&](const Raster8& other) {
    EXPECT_EQ(other.width, calibrated.width);
    EXPECT_EQ(other.height, calibrated.height);
    double sum = 0;
    int64_t n = 0;
    for (int y = 0; y < calibrated.height; ++y) {
      for (int x = 0; x < calibrated.width; ++x) {
        if (calibrated.at(x, y, 3) != 255 || other.at(x, y, 3) != 255) continue;
        for (int c = 0; c < 3; ++c) sum += std::abs(calibrated.at(x, y, c) - other.at(x, y, c));
        ++n;
      }
    }
    EXPECT_GT(n, int64_t{calibrated.width} * calibrated.height / 2);
    return sum / (3.0 * std::max<int64_t>(n, 1));
  };
  const double with_lens = mean_difference(ReadImageFile(root_ / "folder.tif").value());
  const double without = mean_difference(ReadImageFile(root_ / "folder_no_lens.tif").value());
  std::printf("render, folder form: mean difference to the calibrated render %.2f grey levels "
              "through the alignment's lens, %.2f with a lens of no distortion\n",
              with_lens, without);
  EXPECT_LT(with_lens, 0.5 * without);
}

TEST_F(RenderCommandTest, ErrorsAreOneLineNamingTheFileOrField) {
  const auto one_line = [](const std::string& err) {
    return !err.empty() && err.find('\n') == err.size() - 1;
  };
  Alignment other = AlignmentFromTruth(*truth_);
  other.images[2].path = "images/elsewhere.jpg";
  ASSERT_TRUE(SaveAlignment(other, root_ / "other.json").ok());
  const auto mismatch = Render("e1", "", root_ / "other.json");
  EXPECT_EQ(mismatch.exit_code, 2);
  EXPECT_TRUE(one_line(mismatch.err)) << mismatch.err;
  EXPECT_NE(mismatch.err.find("other.json: images[2].path"), std::string::npos) << mismatch.err;

  const auto missing = Render("e2", "", root_ / "no-such-alignment.json");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_TRUE(one_line(missing.err)) << missing.err;
  EXPECT_NE(missing.err.find("no-such-alignment.json"), std::string::npos) << missing.err;

  // A survey whose image is gone: the error names the image file.
  const fs::path broken = root_ / "broken";
  fs::remove_all(broken);
  fs::copy(survey_, broken, fs::copy_options::recursive);
  fs::remove(broken / truth_->images[5].path);
  const auto gone = RunSoffit("-q render " + Quoted(broken / "survey.json") + " " +
                              Quoted(alignment_) + " -o " + Quoted(root_ / "e3"));
  EXPECT_NE(gone.exit_code, 0);
  EXPECT_TRUE(one_line(gone.err)) << gone.err;
  EXPECT_NE(gone.err.find(fs::path(truth_->images[5].path).filename().string()), std::string::npos)
      << gone.err;
  EXPECT_FALSE(fs::exists(root_ / "e3.tif"));
  // Unless asked to go on without it.
  const auto skipped =
      RunSoffit("-q render " + Quoted(broken / "survey.json") + " " + Quoted(alignment_) + " -o " +
                Quoted(root_ / "e3") + " --on-bad-image skip --format tiff");
  EXPECT_EQ(skipped.exit_code, 0) << skipped.err;
  EXPECT_NE(skipped.err.find("skipping " + truth_->images[5].path), std::string::npos)
      << skipped.err;
  EXPECT_TRUE(fs::exists(root_ / "e3.tif"));

  const auto kernel = Render("e4", "--interpolation nearest");
  EXPECT_EQ(kernel.exit_code, 2);
  EXPECT_NE(kernel.err.find("--interpolation"), std::string::npos) << kernel.err;
}

}  // namespace
}  // namespace soffit
