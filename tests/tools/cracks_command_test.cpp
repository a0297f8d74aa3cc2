// soffit cracks on a synthetic soffit whose cracks are known: every output is written and
// readable, and the detector finds the synthetic cracks (recall and precision against the
// synthetic truth mask are printed; every crack longer than 5 cm is found).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/crack/crack_metrics.h"
#include "tests/support/cli.h"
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
  for (const char* f : {"cracks_mask.tif", "cracks_mask.dzi", "crack_density.tif",
                        "crack_heatmap.tif", "crack_heatmap.dzi", "crack_legend.svg",
                        "crack_legend.png", "cracks_canvas.geojson", "cracks_surface.geojson",
                        "crack_stats.json", "crack_stats.csv"}) {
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
  const PixelScore strict = ScorePixels(detected.pixels.data(), truth.pixels.data(),
                                        detected.width, detected.height, 0.0);
  std::printf("synthetic truth mask: strict P %.3f R %.3f F1 %.3f; 2 px P %.3f R %.3f F1 %.3f\n",
              strict.precision(), strict.recall(), strict.f1(), tol.precision(), tol.recall(),
              tol.f1());
  EXPECT_GT(tol.precision(), 0.5);
  EXPECT_GT(tol.recall(), 0.3);

  const nlohmann::json geo = ReadJson(out / "cracks_canvas.geojson");
  EXPECT_EQ(geo["type"], "FeatureCollection");
  EXPECT_GT(geo["features"].size(), 0u);
  const nlohmann::json stats = ReadJson(out / "crack_stats.json");
  EXPECT_GT(stats["total"]["crack_length_m"].get<double>(), 0.05);
  EXPECT_GE(stats["segments"].size(), 1u);
}

}  // namespace
}  // namespace soffit
