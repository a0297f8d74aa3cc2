// soffit cracks on a synthetic soffit whose cracks are known: every output is written and
// readable, and the detector finds the synthetic cracks (recall and precision against the
// synthetic truth mask are printed; every crack longer than 5 cm is found).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/crack/crack_metrics.h"
#include "io/progress.h"
#include "tools/crack/crack_job.h"
#include "tests/support/cli.h"
#include "tools/synth/crack_network.h"
#include "tools/synth/image_file_writer.h"
#include "tools/synth/synth_canvas_render.h"
#include "tools/synth/synth_params.h"
#include "tools/synth/synth_scene.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::RunSoffit;

constexpr uint64_t kSeed = 3;

struct SynthCanvas {
  SynthScene scene;
  CanvasGeometry canvas;
  fs::path image;
};

// The true texture of a whole tiny survey's canvas as a PNG (no resolution tags).
const SynthCanvas& Canvas() {
  static const SynthCanvas* c = [] {
    auto* out = new SynthCanvas;
    SynthParams p = SynthPreset("tiny").value();
    p.seed = kSeed;
    out->scene = BuildSynthScene(p).value();
    out->canvas = out->scene.layout.canvas();
    out->image = fs::path(::testing::TempDir()) / "cracks_test_canvas.png";
    const CanvasRect rect{0, 0, static_cast<int>(out->canvas.width),
                          static_cast<int>(out->canvas.height)};
    const Raster8 tex = RenderTrueTexture(*out->scene.surface, out->canvas, rect);
    auto w = ImageFileWriter::Open(out->image, tex.width, tex.height, 3).value();
    for (int y = 0; y < tex.height; ++y) EXPECT_TRUE(w->WriteRow(y, tex.row(y)).ok());
    EXPECT_TRUE(w->Commit().ok());
    return out;
  }();
  return *c;
}

nlohmann::json ReadJson(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

TEST(CracksCommandTest, WritesEveryLayerAndFindsTheSyntheticCracks) {
  const SynthCanvas& c = Canvas();
  const fs::path out = fs::path(::testing::TempDir()) / "cracks_test_out";
  fs::remove_all(out);
  const auto r = RunSoffit("-q cracks " + c.image.string() + " --mm-per-pixel 0.5 --threads 2 -o " +
                           out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f :
       {"cracks_mask.tif", "cracks_mask.dzi", "crack_density.tif", "crack_heatmap.tif",
        "crack_heatmap.dzi", "crack_legend.svg", "crack_legend.png", "cracks_canvas.geojson",
        "cracks_surface.geojson", "crack_stats.json", "crack_stats.csv"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  std::printf("%s", r.out.c_str());

  // Pixel scores of the detected mask against the synthetic truth mask.
  const Raster8 detected = ReadImageFile(out / "cracks_mask.tif").value();
  ASSERT_EQ(detected.width, c.canvas.width);
  const CanvasRect rect{0, 0, static_cast<int>(c.canvas.width), static_cast<int>(c.canvas.height)};
  const Raster8 truth = RenderCrackMask(*c.scene.surface, c.canvas, rect);
  const PixelScore tol = ScorePixels(detected.pixels.data(), truth.pixels.data(), detected.width,
                                     detected.height, 2.0);
  const PixelScore strict = ScorePixels(detected.pixels.data(), truth.pixels.data(), detected.width,
                                        detected.height, 0.0);
  std::printf("synthetic truth mask: strict P %.3f R %.3f F1 %.3f; 2 px P %.3f R %.3f F1 %.3f\n",
              strict.precision(), strict.recall(), strict.f1(), tol.precision(), tol.recall(),
              tol.f1());
  EXPECT_GT(tol.precision(), 0.7);
  EXPECT_GT(tol.recall(), 0.6);

  // Every truth crack polyline, sampled every pixel inside the canvas: found where the
  // detected mask has a pixel within 3 px.
  auto near_detection = [&](double x, double y) {
    for (int dy = -3; dy <= 3; ++dy) {
      for (int dx = -3; dx <= 3; ++dx) {
        const int64_t px = std::llround(x) + dx, py = std::llround(y) + dy;
        if (px >= 0 && py >= 0 && px < detected.width && py < detected.height &&
            dx * dx + dy * dy <= 9 && detected.at(px, py) != 0) {
          return true;
        }
      }
    }
    return false;
  };
  int resolvable = 0;
  for (const SynthCrackPolyline& line : c.scene.surface->cracks().polylines()) {
    double inside = 0, found = 0, width = 0, contrast = 0, run = 0, longest_miss = 0;
    Eigen::Vector2d miss_at(0, 0);
    for (size_t i = 1; i < line.uv.size(); ++i) {
      const Eigen::Vector2d a = c.canvas.CanvasFromUv(line.uv[i - 1]);
      const Eigen::Vector2d b = c.canvas.CanvasFromUv(line.uv[i]);
      const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm())));
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector2d p = a + (b - a) * ((k + 0.5) / n);
        if (p.x() < 0 || p.y() < 0 || p.x() >= c.canvas.width || p.y() >= c.canvas.height) continue;
        const double step = (b - a).norm() / n;
        inside += step;
        const bool hit = near_detection(p.x(), p.y());
        found += hit ? step : 0;
        run = hit ? 0 : run + step;
        if (run > longest_miss) {
          longest_miss = run;
          miss_at = p;
        }
        width += line.width_m[i] * step;
        contrast += line.contrast[i] * step;
      }
    }
    if (inside <= 0) continue;
    const double mean_width_mm = width / inside * 1e3;
    std::printf(
        "truth crack %.0f mm inside, %.0f%% found, longest miss %.0f mm at (%.0f, %.0f), "
        "mean width %.2f mm, contrast %.2f\n",
        inside * 0.5, 100 * found / inside, longest_miss * 0.5, miss_at.x(), miss_at.y(),
        mean_width_mm, contrast / inside);
    // A crack the canvas resolves (at least a pixel wide on average) and longer than 5 cm
    // must be found over most of its length. Thinner ones (sub-pixel branches) are reported.
    if (inside * 0.5 > 50 && mean_width_mm >= 0.5) {
      ++resolvable;
      EXPECT_GE(found / inside, 0.6) << "a crack of " << inside * 0.5 << " mm was missed";
    }
  }
  EXPECT_GE(resolvable, 1) << "the test canvas should hold a known crack";

  const nlohmann::json geo = ReadJson(out / "cracks_canvas.geojson");
  EXPECT_EQ(geo["type"], "FeatureCollection");
  EXPECT_GT(geo["features"].size(), 0u);
  const nlohmann::json stats = ReadJson(out / "crack_stats.json");
  EXPECT_GT(stats["total"]["crack_length_m"].get<double>(), 0.05);
  EXPECT_GE(stats["segments"].size(), 1u);
}

// In `soffit mosaic` the crack stage runs beside what the earlier stages left resident: that
// comes off its caches, never off its tiling, so the layers are those of a fresh process.
TEST(CracksCommandTest, MemoryCarriedFromEarlierStagesShrinksTheCachesNotTheLayers) {
  const SynthCanvas& c = Canvas();
  Progress::SetQuiet(true);
  CrackJobOptions o;
  o.memory_budget = int64_t{512} << 20;
  o.threads = 2;
  o.mm_per_pixel = 0.5;
  const fs::path root = fs::path(::testing::TempDir()) / "cracks_carried";
  fs::remove_all(root);
  const CrackJobReport alone = RunCrackJob(c.image, root / "alone", o).value();
  o.carried_bytes = int64_t{96} << 20;
  const CrackJobReport carried = RunCrackJob(c.image, root / "carried", o).value();
  EXPECT_LE(carried.plan.image_cache + carried.plan.tile_cache,
            alone.plan.image_cache + alone.plan.tile_cache - (int64_t{64} << 20));
  EXPECT_EQ(carried.scratch_bytes, alone.scratch_bytes);
  for (const char* f : {"cracks_mask.tif", "crack_density.tif", "cracks_canvas.geojson",
                        "crack_stats.csv"}) {
    std::ifstream a(root / "alone" / f, std::ios::binary), b(root / "carried" / f, std::ios::binary);
    const std::string bytes_a((std::istreambuf_iterator<char>(a)), {});
    const std::string bytes_b((std::istreambuf_iterator<char>(b)), {});
    EXPECT_FALSE(bytes_a.empty()) << f;
    EXPECT_TRUE(bytes_a == bytes_b) << f << " differs";
  }
}

TEST(CrackTrainEvalCommandTest, TrainOnSyntheticPatchesThenEvaluate) {
  const fs::path dir = fs::path(::testing::TempDir()) / "crack_train_test";
  fs::remove_all(dir);
  const std::string model = (dir / "model.yml.gz").string();
  const auto train =
      RunSoffit("-q crack-train --synth 12 --seed 5 --folds 3 --trees 10 --save-patches " +
                (dir / "patches").string() + " -o " + model + " --json");
  ASSERT_EQ(train.exit_code, 0) << train.err;
  const nlohmann::json t = nlohmann::json::parse(train.out);
  for (const char* kind : {"rf", "boost", "svm"}) {
    ASSERT_TRUE(t["cross_validation"].contains(kind)) << kind;
  }
  // Twelve patches are little (the SVM needs more); the forest already learns something.
  EXPECT_GT(t["cross_validation"]["rf"]["accuracy"].get<double>(), 0.65);
  EXPECT_GT(t["samples"]["crack"].get<int>(), 20);
  EXPECT_TRUE(fs::exists(dir / "patches" / "images" / "00011.png"));

  const auto eval = RunSoffit("-q crack-eval --model " + model + " --images " +
                              (dir / "patches" / "images").string() + " --masks " +
                              (dir / "patches" / "masks").string() + " --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const nlohmann::json e = nlohmann::json::parse(eval.out);
  EXPECT_EQ(e["images"], 12);
  EXPECT_GT(e["blocks"]["accuracy"].get<double>(), 0.7);
  EXPECT_TRUE(e["pixels"]["strict"].contains("f1"));
  EXPECT_GE(e["pixels"]["tolerant"]["f1"].get<double>(), e["pixels"]["strict"]["f1"].get<double>());

  // The shipped default model, found without --model.
  const auto def = RunSoffit("-q crack-eval --images " + (dir / "patches" / "images").string() +
                             " --masks " + (dir / "patches" / "masks").string() + " --fold 0/3");
  ASSERT_EQ(def.exit_code, 0) << def.err;
  EXPECT_NE(def.out.find("crack_default.yml.gz"), std::string::npos) << def.out;
}

TEST(CrackTrainEvalCommandTest, BadInputIsOneLineAndExitCodeTwo) {
  const auto none = RunSoffit("crack-train -o x.yml");
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("--synth"), std::string::npos) << none.err;
  const auto missing = RunSoffit("crack-eval --model /nonexistent.yml --images . --masks .");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 1) << missing.err;
  const auto no_gsd = RunSoffit("cracks " + Canvas().image.string() + " -o " +
                                (fs::path(::testing::TempDir()) / "x").string());
  EXPECT_EQ(no_gsd.exit_code, 2);
  EXPECT_NE(no_gsd.err.find("--mm-per-pixel"), std::string::npos) << no_gsd.err;
  const auto mm_without_gsd = RunSoffit("crack-train --synth 4 --block-size 7.5mm -o x.yml");
  EXPECT_EQ(mm_without_gsd.exit_code, 2);
  EXPECT_NE(mm_without_gsd.err.find("--mm-per-pixel"), std::string::npos) << mm_without_gsd.err;
  const auto bad_size = RunSoffit("crack-train --synth 4 --block-size 15.5 -o x.yml");
  EXPECT_EQ(bad_size.exit_code, 2);
  EXPECT_NE(bad_size.err.find("--block-size"), std::string::npos) << bad_size.err;
}

// The block size in millimetres becomes the nearest odd pixel count at the given GSD.
TEST(CrackTrainEvalCommandTest, BlockSizeInMillimetres) {
  const fs::path model = fs::path(::testing::TempDir()) / "crack_block_mm.yml";
  const auto r = RunSoffit("-q crack-train --synth 4 --seed 3 --folds 0 --trees 4 --block-size "
                           "10mm --mm-per-pixel 0.5 -o " + model.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["block_size"], 21);
  fs::remove(model);
}

}  // namespace
}  // namespace soffit
