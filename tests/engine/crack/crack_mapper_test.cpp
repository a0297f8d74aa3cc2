// MapCracks over a canvas in tiles: the density equals a direct count of crack blocks in each
// window, and every output (density, mask, polylines) is the same whatever the tile sizes,
// token count and cache budget.
#include "engine/crack/crack_mapper.h"

#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <random>
#include <vector>

namespace soffit {
namespace {

// A textured grey canvas with a few dark wavy cracks and a no-data corner.
struct TestCanvas : CrackCanvasSource {
  int64_t w = 700, h = 520;
  std::vector<uint8_t> grey, valid, truth;
  TestCanvas() {
    std::mt19937 rng(8);
    std::normal_distribution<float> noise(0.f, 7.f);
    grey.resize(w * h);
    valid.assign(w * h, 1);
    truth.assign(w * h, 0);
    for (int64_t y = 0; y < h; ++y) {
      for (int64_t x = 0; x < w; ++x) {
        bool crack = false;
        for (int k = 0; k < 3; ++k) {
          const double cy = 90 + 170 * k + 25 * std::sin(x * 0.021 + k);
          const double half = 0.6 + 0.8 * (1 + std::sin(x * 0.013 * (k + 1)));
          crack |= std::abs(y - cy) <= half && x > 40 * k;
        }
        const double cx = 350 + 30 * std::sin(y * 0.03);
        crack |= std::abs(x - cx) <= 1.0 && y > 200;
        grey[y * w + x] =
            static_cast<uint8_t>(std::clamp((crack ? 75.f : 150.f) + noise(rng), 0.f, 255.f));
        truth[y * w + x] = crack ? 255 : 0;
        if (x > 600 && y > 430) valid[y * w + x] = 0;
      }
    }
  }
  int64_t width() const override { return w; }
  int64_t height() const override { return h; }
  Status Read(int64_t x, int64_t y, int rw, int rh, uint8_t* g, uint8_t* v) const override {
    for (int j = 0; j < rh; ++j) {
      std::copy_n(&grey[(y + j) * w + x], rw, g + j * rw);
      std::copy_n(&valid[(y + j) * w + x], rw, v + j * rw);
    }
    return Status::Ok();
  }
};

// Keeps level 0 of a pyramid in memory.
class CaptureSink : public PyramidSink {
 public:
  Status Begin(const PyramidInfo& info, const LevelReader& reader) override {
    info_ = info;
    reader_ = &reader;
    pixels_.assign(info.width * info.height * info.bytes_per_pixel(), 0);
    return Status::Ok();
  }
  Status RowsReady(int level, int64_t rows) override {
    if (level != 0) return Status::Ok();
    const int64_t bpp = info_.bytes_per_pixel();
    SOFFIT_RETURN_IF_ERROR(reader_->Read(0, 0, done_, info_.width, rows - done_,
                                         pixels_.data() + done_ * info_.width * bpp));
    done_ = rows;
    return Status::Ok();
  }
  Status Finish() override {
    return done_ == info_.height ? Status::Ok() : Status::Internal("short");
  }
  std::string name() const override { return "capture"; }
  const std::vector<uint8_t>& pixels() const { return pixels_; }
  const float* floats() const { return reinterpret_cast<const float*>(pixels_.data()); }

 private:
  PyramidInfo info_;
  const LevelReader* reader_ = nullptr;
  std::vector<uint8_t> pixels_;
  int64_t done_ = 0;
};

const CrackClassifier& Model(const TestCanvas& c) {
  static std::unique_ptr<CrackClassifier> model = [&] {
    CrackSampleOptions so;
    CrackSamples s = SamplesFromImage(c.grey.data(), c.truth.data(), static_cast<int>(c.w),
                                      static_cast<int>(c.h), so, 0);
    ClassifierOptions o;
    o.rf_trees = 20;
    return std::move(CrackClassifier::Train(BalanceSamples(s, 1), o, CrackModelInfo{}).value());
  }();
  return *model;
}

struct MapRun {
  std::vector<uint8_t> mask, density, heatmap;
  CrackMapSummary summary;
};

MapRun MapWith(const TestCanvas& c, CrackMapOptions o, int64_t budget) {
  TileCacheOptions co;
  co.budget_bytes = budget;
  co.store.scratch_dir = ::testing::TempDir();
  auto cache = std::move(TileCache::Create(co).value());
  CaptureSink mask, density, heat;
  CrackMapOutputs out{{&mask}, {&density}, {&heat}};
  auto r = MapCracks(c, Model(c), o, cache.get(), out);
  EXPECT_TRUE(r.ok()) << r.status().message();
  MapRun run;
  run.summary = std::move(r).value();
  run.mask = mask.pixels();
  run.density = density.pixels();
  run.heatmap = heat.pixels();
  return run;
}

CrackMapOptions Options() {
  CrackMapOptions o;
  o.frame.mm_per_pixel = 0.5;
  o.density_window_mm = 60;  // 120 px: windows of 8 x 8 blocks
  o.segment_m = 0.1;
  return o;
}

TEST(CrackMapperTest, OutputsDoNotDependOnTilingTokensOrBudget) {
  const TestCanvas c;
  const MapRun a = MapWith(c, Options(), 256 << 20);
  CrackMapOptions o = Options();
  o.tile_size = 96;
  o.table_tile = 7;
  o.block_tile = 6;
  o.work_tile_blocks = 5;
  o.tokens = 1;
  const MapRun b = MapWith(c, o, 2 << 20);  // a cache of a few tiles: everything spills
  EXPECT_GT(a.summary.crack_blocks, 50);
  EXPECT_EQ(a.summary.crack_blocks, b.summary.crack_blocks);
  EXPECT_EQ(a.summary.valid_blocks, b.summary.valid_blocks);
  EXPECT_TRUE(a.density == b.density) << "density differs with the tiling";
  EXPECT_TRUE(a.mask == b.mask) << "mask differs with the tiling";
  EXPECT_TRUE(a.heatmap == b.heatmap);
  // Polylines are joined across different tile borders, so compare what they measure.
  EXPECT_EQ(a.summary.polylines.crack_count, b.summary.polylines.crack_count);
  EXPECT_NEAR(a.summary.regions.total.crack_length_m, b.summary.regions.total.crack_length_m,
              0.02 * a.summary.regions.total.crack_length_m);
}

TEST(CrackMapperTest, DensityEqualsADirectCountOfCrackBlocks) {
  const TestCanvas c;
  const CrackMapOptions o = Options();
  const MapRun run = MapWith(c, o, 64 << 20);
  // Blocks of the whole canvas at once; those touching no-data are not valid.
  std::vector<CrackBlock> blocks = AnalyzeImage(c.grey.data(), static_cast<int>(c.w),
                                                static_cast<int>(c.h), c.w, o.detect.features);
  ClassifyBlocks(Model(c), -1, &blocks);
  const BlockGrid g = BlockGrid::For(c.w, c.h, 15);
  std::vector<int> crack(blocks.size()), valid(blocks.size());
  for (size_t i = 0; i < blocks.size(); ++i) {
    bool ok = true;
    for (int y = 0; y < blocks[i].h; ++y) {
      for (int x = 0; x < blocks[i].w; ++x) {
        ok &= c.valid[(blocks[i].by * 15 + y) * c.w + blocks[i].bx * 15 + x] != 0;
      }
    }
    valid[i] = ok;
    crack[i] = ok && blocks[i].crack;
  }
  const DensityOptions d = o.density();
  const double half = d.window_px() / 2.0;
  const float* dens = reinterpret_cast<const float*>(run.density.data());
  std::mt19937 rng(4);
  std::uniform_int_distribution<int64_t> px(0, c.w - 1), py(0, c.h - 1);
  for (int k = 0; k < 400; ++k) {
    const int64_t x = k < 4 ? (k % 2) * (c.w - 1) : px(rng);  // corners too
    const int64_t y = k < 4 ? (k / 2) * (c.h - 1) : py(rng);
    // No-data is judged by block: a pixel whose block touches no-data has no density.
    const int64_t own =
        std::min(y / 15, g.blocks_y - 1) * g.blocks_x + std::min(x / 15, g.blocks_x - 1);
    if (!valid[own]) continue;
    int nc = 0, nv = 0;
    for (int64_t by = 0; by < g.blocks_y; ++by) {
      for (int64_t bx = 0; bx < g.blocks_x; ++bx) {
        const double cx = bx * 15 + 7, cy = by * 15 + 7;  // block centre
        if (std::abs(cx - x) <= half && std::abs(cy - y) <= half) {
          nc += crack[by * g.blocks_x + bx];
          nv += valid[by * g.blocks_x + bx];
        }
      }
    }
    const float expected = nv > 0 ? static_cast<float>(static_cast<double>(nc) / nv) : 0.f;
    ASSERT_FLOAT_EQ(dens[y * c.w + x], expected) << x << "," << y;
  }
}

TEST(CrackMapperTest, FindsTheCracksAndReportsRegions) {
  const TestCanvas c;
  const MapRun run = MapWith(c, Options(), 64 << 20);
  const PixelScore tol = ScorePixels(run.mask.data(), c.truth.data(), static_cast<int>(c.w),
                                     static_cast<int>(c.h), 2.0);
  EXPECT_GT(tol.recall(), 0.8);
  EXPECT_GT(tol.precision(), 0.8);
  // Four cracks of 350-700 px (0.5 mm/px): about 1.1 m together.
  EXPECT_GT(run.summary.regions.total.crack_length_m, 0.8);
  EXPECT_LT(run.summary.regions.total.crack_length_m, 1.6);
  EXPECT_EQ(run.summary.regions.segments.size(), 4u);  // 0.35 m of canvas in 0.1 m segments
  double sum = 0;
  for (const CrackRegion& r : run.summary.regions.segments) sum += r.crack_length_m;
  EXPECT_NEAR(sum, run.summary.regions.total.crack_length_m, 1e-9);
}

}  // namespace
}  // namespace soffit
