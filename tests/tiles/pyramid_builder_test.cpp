#include "tiles/pyramid_builder.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <thread>
#include <type_traits>
#include <vector>

namespace soffit {
namespace {

// A whole level in plain memory: the test's reference, never the code under test's.
struct Raster {
  int64_t w = 0, h = 0, bpp = 0;
  std::vector<std::byte> px;
  Raster() = default;
  Raster(int64_t w_, int64_t h_, int64_t bpp_)
      : w(w_), h(h_), bpp(bpp_), px(static_cast<size_t>(w_ * h_ * bpp_)) {}
  std::byte* at(int64_t x, int64_t y) { return px.data() + (y * w + x) * bpp; }
  const std::byte* at(int64_t x, int64_t y) const { return px.data() + (y * w + x) * bpp; }
};

template <typename T>
void ReferenceReduce(const Raster& src, Raster* dst, int channels, bool alpha) {
  for (int64_t y = 0; y < dst->h; ++y) {
    for (int64_t x = 0; x < dst->w; ++x) {
      const int64_t xs[2] = {2 * x, std::min(2 * x + 1, src.w - 1)};
      const int64_t ys[2] = {2 * y, std::min(2 * y + 1, src.h - 1)};
      const T* p[4];  // top-left, top-right, bottom-left, bottom-right
      for (int i = 0; i < 4; ++i) p[i] = reinterpret_cast<const T*>(src.at(xs[i % 2], ys[i / 2]));
      T* out = reinterpret_cast<T*>(dst->at(x, y));
      const int a = channels - 1;
      if constexpr (std::is_floating_point_v<T>) {
        if (alpha) {
          double w[4];
          for (int i = 0; i < 4; ++i) w[i] = std::max<double>(p[i][a], 0.0);
          const double ws = (w[0] + w[1]) + (w[2] + w[3]);
          for (int c = 0; c < a; ++c) {
            const double s = (p[0][c] * w[0] + p[1][c] * w[1]) + (p[2][c] * w[2] + p[3][c] * w[3]);
            out[c] = ws > 0 ? static_cast<T>(s / ws) : T{0};
          }
          out[a] = ((p[0][a] + p[1][a]) + (p[2][a] + p[3][a])) * 0.25f;
        } else {
          for (int c = 0; c < channels; ++c) {
            out[c] = ((p[0][c] + p[1][c]) + (p[2][c] + p[3][c])) * 0.25f;
          }
        }
      } else if (alpha) {
        int64_t ws = 0;
        for (int i = 0; i < 4; ++i) ws += p[i][a];
        for (int c = 0; c < a; ++c) {
          int64_t s = 0;
          for (int i = 0; i < 4; ++i) s += int64_t{p[i][c]} * p[i][a];
          // Round half up: floor(s / ws + 1/2).
          out[c] = ws ? static_cast<T>((2 * s + ws) / (2 * ws)) : T{0};
        }
        out[a] = static_cast<T>((ws + 2) / 4);
      } else {
        for (int c = 0; c < channels; ++c) {
          out[c] = static_cast<T>((int64_t{p[0][c]} + p[1][c] + p[2][c] + p[3][c] + 2) / 4);
        }
      }
    }
  }
}

std::vector<Raster> ReferencePyramid(const PyramidInfo& info, const Raster& base, bool alpha) {
  alpha = alpha && (info.channels == 2 || info.channels == 4);  // the last channel is alpha
  std::vector<Raster> levels{base};
  for (int k = 1; k < info.level_count(); ++k) {
    Raster next(info.level_width(k), info.level_height(k), base.bpp);
    switch (info.sample) {
      case SampleType::kUint8:
        ReferenceReduce<uint8_t>(levels.back(), &next, info.channels, alpha);
        break;
      case SampleType::kUint16:
        ReferenceReduce<uint16_t>(levels.back(), &next, info.channels, alpha);
        break;
      case SampleType::kFloat32:
        ReferenceReduce<float>(levels.back(), &next, info.channels, alpha);
        break;
    }
    levels.push_back(std::move(next));
  }
  return levels;
}

// Noise, with no-data (alpha 0) in a disc and along the left edge when there is alpha.
Raster MakeBase(const PyramidInfo& info, uint32_t seed) {
  Raster r(info.width, info.height, info.bytes_per_pixel());
  std::mt19937 rng(seed);
  const bool has_alpha = info.channels == 2 || info.channels == 4;
  for (int64_t y = 0; y < r.h; ++y) {
    for (int64_t x = 0; x < r.w; ++x) {
      const double dx = x - r.w * 0.6, dy = y - r.h * 0.4;
      const bool no_data = x < r.w / 8 || dx * dx + dy * dy < (r.w * r.w + r.h * r.h) / 50.0;
      for (int c = 0; c < info.channels; ++c) {
        const bool is_alpha = has_alpha && c == info.channels - 1;
        const uint32_t v = rng();
        std::byte* p = r.at(x, y) + c * BytesPerSample(info.sample);
        if (info.sample == SampleType::kUint8) {
          auto s = static_cast<uint8_t>(is_alpha && no_data ? 0 : v & 0xff);
          std::memcpy(p, &s, 1);
        } else if (info.sample == SampleType::kUint16) {
          auto s = static_cast<uint16_t>(is_alpha && no_data ? 0 : v & 0xffff);
          std::memcpy(p, &s, 2);
        } else {
          float s = is_alpha && no_data ? 0.f : static_cast<float>(v % 100000) / 99999.f;
          std::memcpy(p, &s, 4);
        }
      }
    }
  }
  return r;
}

// Records every call, checks the io/pyramid_sink.h contract as it goes, and copies each
// newly announced band of rows through the LevelReader.
class RecordingSink : public PyramidSink {
 public:
  // `consume`: report rows as consumed once read (they are read inside RowsReady), so the
  // builder may free them; Finish then cannot re-read them.
  explicit RecordingSink(int fail_at_rows_call = -1, bool consume = false)
      : fail_at_(fail_at_rows_call), consume_(consume) {}

  Status Begin(const PyramidInfo& info, const LevelReader& reader) override {
    Enter();
    EXPECT_EQ(begins_++, 0);
    info_ = info;
    reader_ = &reader;
    for (int k = 0; k < info.level_count(); ++k) {
      levels_.emplace_back(info.level_width(k), info.level_height(k), info.bytes_per_pixel());
    }
    announced_.assign(static_cast<size_t>(info.level_count()), 0);
    consumed_ = std::vector<std::atomic<int64_t>>(static_cast<size_t>(info.level_count()));
    std::vector<std::byte> pixel(static_cast<size_t>(info.bytes_per_pixel()));
    EXPECT_FALSE(reader.Read(0, 0, 0, 1, 1, pixel.data()).ok()) << "read before announced";
    Leave();
    return Status::Ok();
  }

  Status RowsReady(int level, int64_t rows) override {
    Enter();
    ++rows_calls_;
    EXPECT_EQ(begins_, 1);
    EXPECT_FALSE(finished_);
    EXPECT_FALSE(failed_) << "called after a failed call";
    EXPECT_GE(level, 0);
    EXPECT_LT(level, info_.level_count());
    Raster& r = levels_[static_cast<size_t>(level)];
    int64_t& before = announced_[static_cast<size_t>(level)];
    EXPECT_GT(rows, before) << "level " << level;
    EXPECT_LE(rows, r.h) << "level " << level;
    if (level > 0) {
      // The rows beneath must have been announced first.
      EXPECT_GE(announced_[static_cast<size_t>(level - 1)],
                std::min(2 * rows, levels_[static_cast<size_t>(level - 1)].h))
          << "level " << level << " rows " << rows;
    }
    Status read = reader_->Read(level, 0, before, r.w, rows - before, r.at(0, before));
    EXPECT_TRUE(read.ok()) << read.message();
    before = rows;
    if (consume_) consumed_[static_cast<size_t>(level)].store(rows);
    Leave();
    if (rows_calls_ == fail_at_) {
      failed_ = true;
      return Status::IoError("out.tif: disk full");
    }
    return Status::Ok();
  }

  Status Finish() override {
    Enter();
    EXPECT_FALSE(finished_);
    EXPECT_FALSE(failed_);
    finished_ = true;
    for (size_t k = 0; k < levels_.size(); ++k) {
      // Levels past its own it may hear of (another sink reads them) or not.
      if (static_cast<int>(k) >= levels_read(info_)) continue;
      EXPECT_EQ(announced_[k], levels_[k].h) << "level " << k << " incomplete";
      if (consume_) continue;
      // Announced rows stay readable until Finish returns, however much was spilled since.
      Raster again(levels_[k].w, levels_[k].h, levels_[k].bpp);
      EXPECT_TRUE(reader_->Read(static_cast<int>(k), 0, 0, again.w, again.h, again.px.data()).ok());
      EXPECT_EQ(again.px, levels_[k].px) << "level " << k << " changed after announcement";
    }
    Leave();
    return Status::Ok();
  }

  std::string name() const override { return "recording sink"; }
  // 0: every level (the default); n: only levels [0, n).
  void set_levels_read(int n) { reads_ = n; }
  int levels_read(const PyramidInfo& info) const override {
    return reads_ > 0 ? reads_ : info.level_count();
  }
  int max_level_announced() const {
    int m = -1;
    for (size_t k = 0; k < announced_.size(); ++k) {
      if (announced_[k] > 0) m = static_cast<int>(k);
    }
    return m;
  }
  int64_t RowsConsumed(int level) const override {
    return consume_ ? consumed_[static_cast<size_t>(level)].load() : 0;
  }

  const std::vector<Raster>& levels() const { return levels_; }
  bool finished() const { return finished_; }
  int rows_calls() const { return rows_calls_; }

 private:
  void Enter() { EXPECT_FALSE(in_call_.exchange(true)) << "sink calls overlap"; }
  void Leave() { in_call_.store(false); }

  int fail_at_;
  bool consume_;
  int reads_ = 0;
  std::vector<std::atomic<int64_t>> consumed_;
  PyramidInfo info_;
  const LevelReader* reader_ = nullptr;
  std::vector<Raster> levels_;
  std::vector<int64_t> announced_;
  int begins_ = 0;
  int rows_calls_ = 0;
  bool finished_ = false;
  bool failed_ = false;
  std::atomic<bool> in_call_{false};
};

enum class Order { kRaster, kShuffled, kReverse };

struct RunSpec {
  int tile_size = 64;
  Order order = Order::kRaster;
  bool parallel_producer = false;
  bool write_then_done = false;  // level0().Write + TileDone instead of AddTile
  int64_t budget = int64_t{64} << 20;
  bool consume = false;  // sinks report consumed rows
};

struct Built {
  std::vector<Raster> levels;
  TileCacheStats stats;
};

Built Build(const PyramidInfo& info, const Raster& base, const RunSpec& run) {
  TileCacheOptions options;
  options.budget_bytes = run.budget;
  options.store.scratch_dir = std::filesystem::temp_directory_path() / "soffit-pyramid-test";
  options.store.disk_limit_bytes = -1;
  std::filesystem::create_directories(options.store.scratch_dir);
  auto cache = std::move(TileCache::Create(options)).value();
  RecordingSink sink(-1, run.consume), second(-1, run.consume);
  PyramidBuilderOptions bo;
  bo.tile_size = run.tile_size;
  Result<std::unique_ptr<PyramidBuilder>> created =
      PyramidBuilder::Create(cache.get(), info, {&sink, &second}, bo);
  EXPECT_TRUE(created.ok()) << created.status().message();
  auto builder = std::move(created).value();
  EXPECT_EQ(builder->level_count(), info.level_count());

  std::vector<std::pair<int64_t, int64_t>> tiles;
  for (int64_t ty = 0; ty < builder->tiles_y(0); ++ty) {
    for (int64_t tx = 0; tx < builder->tiles_x(0); ++tx) tiles.emplace_back(tx, ty);
  }
  if (run.order == Order::kShuffled) std::shuffle(tiles.begin(), tiles.end(), std::mt19937(99));
  if (run.order == Order::kReverse) std::reverse(tiles.begin(), tiles.end());
  const int64_t ts = run.tile_size;
  auto produce = [&](size_t i) {
    const auto [tx, ty] = tiles[i];
    const std::byte* origin = base.at(tx * ts, ty * ts);
    const int64_t stride = base.w * base.bpp;
    if (run.write_then_done) {
      TiledCanvas& level0 = builder->level0();
      ASSERT_TRUE(
          level0
              .Write(tx * ts, ty * ts, level0.TileWidth(tx), level0.TileHeight(ty), origin, stride)
              .ok());
      ASSERT_TRUE(builder->TileDone(tx, ty).ok());
    } else {
      Status s = builder->AddTile(tx, ty, origin, stride);
      ASSERT_TRUE(s.ok()) << s.message();
    }
  };
  if (run.parallel_producer) {
    tbb::parallel_for(size_t{0}, tiles.size(), produce);
  } else {
    for (size_t i = 0; i < tiles.size(); ++i) produce(i);
  }
  Status finished = builder->Finish();
  EXPECT_TRUE(finished.ok()) << finished.message();
  EXPECT_TRUE(sink.finished());
  EXPECT_TRUE(second.finished());
  for (size_t k = 0; k < sink.levels().size(); ++k) {
    EXPECT_EQ(sink.levels()[k].px, second.levels()[k].px) << "sinks disagree at level " << k;
  }
  Built built{sink.levels(), cache->stats()};
  builder.reset();
  EXPECT_EQ(cache->bytes_held(), 0);  // the levels' layers are gone with the builder
  return built;
}

void ExpectSameLevels(const std::vector<Raster>& got, const std::vector<Raster>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t k = 0; k < want.size(); ++k) {
    ASSERT_EQ(got[k].w, want[k].w);
    ASSERT_EQ(got[k].h, want[k].h);
    if (got[k].px != want[k].px) {
      for (int64_t i = 0; i < static_cast<int64_t>(want[k].px.size()); ++i) {
        if (got[k].px[i] != want[k].px[i]) {
          const int64_t pixel = i / want[k].bpp;
          ADD_FAILURE() << "level " << k << " (" << want[k].w << "x" << want[k].h
                        << ") differs first at pixel (" << pixel % want[k].w << ","
                        << pixel / want[k].w << ") byte " << i % want[k].bpp;
          return;
        }
      }
    }
  }
}

PyramidInfo Info(int64_t w, int64_t h, int channels, SampleType sample) {
  PyramidInfo info;
  info.width = w;
  info.height = h;
  info.channels = channels;
  info.sample = sample;
  return info;
}

struct SizeCase {
  int64_t w, h;
  int channels;
  SampleType sample;
  int tile_size;
};

std::string CaseName(const ::testing::TestParamInfo<SizeCase>& p) {
  const char* sample[] = {"u8", "u16", "f32"};
  return std::to_string(p.param.w) + "x" + std::to_string(p.param.h) + "x" +
         std::to_string(p.param.channels) + sample[static_cast<int>(p.param.sample)] + "_tile" +
         std::to_string(p.param.tile_size);
}

class PyramidLevels : public ::testing::TestWithParam<SizeCase> {};

TEST_P(PyramidLevels, EqualADirectReferenceReduction) {
  const SizeCase c = GetParam();
  const PyramidInfo info = Info(c.w, c.h, c.channels, c.sample);
  const Raster base = MakeBase(info, 3);
  const auto want = ReferencePyramid(info, base, /*alpha=*/true);
  RunSpec run;
  run.tile_size = c.tile_size;
  run.order = Order::kShuffled;
  run.parallel_producer = true;
  ExpectSameLevels(Build(info, base, run).levels, want);
}

INSTANTIATE_TEST_SUITE_P(Sizes, PyramidLevels,
                         ::testing::Values(SizeCase{1, 1, 3, SampleType::kUint8, 64},
                                           SizeCase{255, 257, 3, SampleType::kUint8, 64},
                                           SizeCase{255, 257, 4, SampleType::kUint8, 256},
                                           SizeCase{1025, 3, 2, SampleType::kUint16, 64},
                                           SizeCase{3, 1025, 1, SampleType::kUint16, 32},
                                           SizeCase{300, 200, 4, SampleType::kUint16, 64},
                                           SizeCase{130, 67, 4, SampleType::kFloat32, 32},
                                           SizeCase{97, 61, 1, SampleType::kFloat32, 16},
                                           SizeCase{2, 2, 2, SampleType::kUint8, 2}),
                         CaseName);

// A flat TIFF reads level 0 only: the builder then reduces nothing. With a second sink that
// reads every level, every level is made again, and both see the same level 0.
TEST(PyramidBuilderTest, MakesOnlyTheLevelsItsSinksRead) {
  const PyramidInfo info = Info(300, 200, 4, SampleType::kUint8);
  ASSERT_GT(info.level_count(), 3);
  const Raster base = MakeBase(info, 5);
  const auto want = ReferencePyramid(info, base, /*alpha=*/true);
  for (const int second_reads : {-1, 2, 0}) {
    TileCacheOptions options;
    options.budget_bytes = int64_t{16} << 20;
    options.store.scratch_dir = std::filesystem::temp_directory_path();
    options.store.disk_limit_bytes = -1;
    auto cache = std::move(TileCache::Create(options)).value();
    RecordingSink flat, second;
    flat.set_levels_read(1);
    second.set_levels_read(second_reads);
    std::vector<PyramidSink*> sinks{&flat};
    if (second_reads >= 0) sinks.push_back(&second);
    PyramidBuilderOptions bo;
    bo.tile_size = 64;
    auto builder = std::move(PyramidBuilder::Create(cache.get(), info, sinks, bo)).value();
    const int made = second_reads < 0 ? 1 : second_reads == 0 ? info.level_count() : 2;
    EXPECT_EQ(builder->level_count(), made) << second_reads;
    for (int64_t ty = 0; ty < builder->tiles_y(0); ++ty) {
      for (int64_t tx = 0; tx < builder->tiles_x(0); ++tx) {
        ASSERT_TRUE(builder->AddTile(tx, ty, base.at(tx * 64, ty * 64), base.w * base.bpp).ok());
      }
    }
    ASSERT_TRUE(builder->Finish().ok());
    EXPECT_TRUE(flat.finished());
    EXPECT_EQ(flat.levels()[0].px, want[0].px);
    EXPECT_EQ(flat.max_level_announced(), made - 1) << "row sinks hear every level made";
    if (second_reads >= 0) {
      EXPECT_EQ(second.max_level_announced(), made - 1);
      for (int k = 0; k < made; ++k) EXPECT_EQ(second.levels()[k].px, want[k].px) << k;
    }
  }
}

TEST(PyramidBuilderTest, IdenticalWhateverTileOrderAndThreadCount) {
  const PyramidInfo info = Info(511, 385, 4, SampleType::kUint8);
  const Raster base = MakeBase(info, 11);
  std::vector<Raster> one_thread;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    RunSpec run;
    run.order = Order::kRaster;
    one_thread = Build(info, base, run).levels;
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    RunSpec run;
    run.order = Order::kShuffled;
    run.parallel_producer = true;
    ExpectSameLevels(Build(info, base, run).levels, one_thread);
  }
  RunSpec reverse;
  reverse.order = Order::kReverse;
  reverse.write_then_done = true;
  reverse.parallel_producer = true;
  ExpectSameLevels(Build(info, base, reverse).levels, one_thread);
  ExpectSameLevels(one_thread, ReferencePyramid(info, base, true));
}

TEST(PyramidBuilderTest, TightBudgetSpillsButStaysBoundedAndExact) {
  const PyramidInfo info = Info(700, 450, 3, SampleType::kUint8);
  const Raster base = MakeBase(info, 17);
  const int ts = 32;
  const int threads = tbb::this_task_arena::max_concurrency() + 1;  // workers + this thread
  const int64_t tile_bytes = int64_t{ts} * ts * info.bytes_per_pixel();
  RunSpec run;
  run.tile_size = ts;
  run.order = Order::kShuffled;
  run.parallel_producer = true;
  run.budget = PyramidBuilder::MinimumBudgetBytes(info, ts, 2);
  Built built = Build(info, base, run);
  SCOPED_TRACE(built.stats.ToString());
  std::printf("%s\n", built.stats.ToString().c_str());
  ExpectSameLevels(built.levels, ReferencePyramid(info, base, true));
  EXPECT_GT(built.stats.dirty_evictions, 0);
  EXPECT_GT(built.stats.bytes_reread, 0);
  // Each thread pins at most 5 tiles (a reduction) or 1 (a producer write, a sink read).
  EXPECT_LE(built.stats.peak_bytes, run.budget + int64_t{5} * threads * tile_bytes);
}

TEST(PyramidBuilderTest, ConsumedRowsAreFreedNotSpilled) {
  // The whole pyramid (about 9.6 MB) is far above the budget (about 0.9 MB): without sinks that
  // report consumption the levels must spill; with them, nothing does.
  const PyramidInfo info = Info(2000, 1200, 3, SampleType::kUint8);
  const Raster base = MakeBase(info, 23);
  RunSpec run;
  run.tile_size = 32;
  run.budget = PyramidBuilder::SuggestedBudgetBytes(info, run.tile_size, 2);
  run.consume = true;
  Built freed = Build(info, base, run);
  SCOPED_TRACE(freed.stats.ToString());
  ExpectSameLevels(freed.levels, ReferencePyramid(info, base, true));
  EXPECT_EQ(freed.stats.dirty_evictions, 0);
  EXPECT_EQ(freed.stats.bytes_spilled, 0);
  EXPECT_LE(freed.stats.peak_bytes, run.budget);

  run.consume = false;
  Built kept = Build(info, base, run);
  ExpectSameLevels(kept.levels, freed.levels);
  EXPECT_GT(kept.stats.bytes_spilled, 0) << "the budget was meant to be too small to keep all";
}

// Feeds every level-0 tile from `threads` plain std::threads (dealt round robin, in shuffled
// order), which have exited by the time Finish runs.
std::vector<Raster> BuildFromPlainThreads(const PyramidInfo& info, const Raster& base, int threads,
                                          TileCacheStats* stats) {
  TileCacheOptions options;
  options.budget_bytes = 48 * 32 * 32 * info.bytes_per_pixel();  // spills, so the store is used
  options.store.scratch_dir = std::filesystem::temp_directory_path();
  auto cache = std::move(TileCache::Create(options)).value();
  RecordingSink sink;
  PyramidBuilderOptions bo;
  bo.tile_size = 32;
  auto builder = std::move(PyramidBuilder::Create(cache.get(), info, {&sink}, bo)).value();
  std::vector<int64_t> order(static_cast<size_t>(builder->tiles_x(0) * builder->tiles_y(0)));
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
  std::shuffle(order.begin(), order.end(), std::mt19937(5));
  std::atomic<int> failures{0};
  std::vector<std::thread> producers;
  for (int t = 0; t < threads; ++t) {
    producers.emplace_back([&, t] {
      for (size_t i = static_cast<size_t>(t); i < order.size(); i += static_cast<size_t>(threads)) {
        const int64_t tx = order[i] % builder->tiles_x(0), ty = order[i] / builder->tiles_x(0);
        if (!builder->AddTile(tx, ty, base.at(tx * 32, ty * 32), base.w * base.bpp).ok()) {
          ++failures;
        }
      }
    });
  }
  for (auto& p : producers) p.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_TRUE(builder->Finish().ok());
  EXPECT_TRUE(sink.finished());
  *stats = cache->stats();
  return sink.levels();
}

TEST(PyramidBuilderTest, ProducersOnPlainThreadsThatExitBeforeFinish) {
  // Producers need not be TBB workers (e.g. a reader thread per source).
  const PyramidInfo info = Info(333, 222, 3, SampleType::kUint8);
  const Raster base = MakeBase(info, 23);
  TileCacheStats stats;
  ExpectSameLevels(BuildFromPlainThreads(info, base, 3, &stats),
                   ReferencePyramid(info, base, true));
}

TEST(PyramidBuilderTest, PlainThreadProducersWithSerialRows) {
  // With TBB limited to one thread the row split runs on the calling thread, so every
  // cross-thread edge in the builder is a mutex, an atomic or a join: the configuration in
  // which ThreadSanitizer (blind to the uninstrumented libtbb) checks the builder's own
  // synchronisation — frontiers, counters, the announcement queue, the sink lock, the cache.
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
  const PyramidInfo info = Info(300, 190, 4, SampleType::kUint16);
  const Raster base = MakeBase(info, 29);
  TileCacheStats stats;
  ExpectSameLevels(BuildFromPlainThreads(info, base, 4, &stats),
                   ReferencePyramid(info, base, true));
  EXPECT_GT(stats.dirty_evictions, 0);
}

TEST(PyramidBuilderTest, AlphaWeightingCanBeTurnedOff) {
  const PyramidInfo info = Info(90, 70, 2, SampleType::kUint8);
  const Raster base = MakeBase(info, 5);
  TileCacheOptions options;
  options.store.scratch_dir = std::filesystem::temp_directory_path();
  auto cache = std::move(TileCache::Create(options)).value();
  RecordingSink sink;
  PyramidBuilderOptions bo;
  bo.tile_size = 16;
  bo.alpha_weighted = false;
  auto builder = std::move(PyramidBuilder::Create(cache.get(), info, {&sink}, bo)).value();
  for (int64_t ty = 0; ty < builder->tiles_y(0); ++ty) {
    for (int64_t tx = 0; tx < builder->tiles_x(0); ++tx) {
      ASSERT_TRUE(builder->AddTile(tx, ty, base.at(tx * 16, ty * 16), base.w * base.bpp).ok());
    }
  }
  ASSERT_TRUE(builder->Finish().ok());
  ExpectSameLevels(sink.levels(), ReferencePyramid(info, base, /*alpha=*/false));
}

class PyramidErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    TileCacheOptions options;
    options.store.scratch_dir = std::filesystem::temp_directory_path();
    cache_ = std::move(TileCache::Create(options)).value();
  }
  std::unique_ptr<TileCache> cache_;
  const PyramidInfo info_ = Info(100, 100, 1, SampleType::kUint8);
  const std::vector<std::byte> tile_ = std::vector<std::byte>(32 * 32, std::byte{9});
};

TEST_F(PyramidErrors, TileReportedTwiceOrOutsideIsAnError) {
  RecordingSink sink;
  PyramidBuilderOptions bo;
  bo.tile_size = 32;
  auto builder = std::move(PyramidBuilder::Create(cache_.get(), info_, {&sink}, bo)).value();
  ASSERT_TRUE(builder->AddTile(0, 0, tile_.data(), 32).ok());
  Status twice = builder->TileDone(0, 0);
  EXPECT_FALSE(twice.ok());
  EXPECT_NE(twice.message().find("twice"), std::string::npos) << twice.message();
  EXPECT_FALSE(builder->TileDone(4, 0).ok());
  EXPECT_FALSE(builder->TileDone(-1, 0).ok());
}

TEST_F(PyramidErrors, FinishWithMissingTilesIsAnErrorAndSinksAreNotFinished) {
  RecordingSink sink;
  PyramidBuilderOptions bo;
  bo.tile_size = 32;
  auto builder = std::move(PyramidBuilder::Create(cache_.get(), info_, {&sink}, bo)).value();
  for (int64_t t = 0; t < 16; ++t) {
    if (t == 6) continue;
    ASSERT_TRUE(builder->AddTile(t % 4, t / 4, tile_.data(), 32).ok());
  }
  Status s = builder->Finish();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("(2,1)"), std::string::npos) << s.message();
  EXPECT_FALSE(sink.finished());
}

TEST_F(PyramidErrors, AFailedSinkCallStopsEveryCall) {
  RecordingSink failing(/*fail_at_rows_call=*/2), other;
  PyramidBuilderOptions bo;
  bo.tile_size = 32;
  auto builder =
      std::move(PyramidBuilder::Create(cache_.get(), info_, {&failing, &other}, bo)).value();
  Status first_error;
  for (int64_t t = 0; t < 16 && first_error.ok(); ++t) {
    first_error = builder->AddTile(t % 4, t / 4, tile_.data(), 32);
  }
  Status s = builder->Finish();
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "out.tif: disk full");
  EXPECT_EQ(builder->TileDone(0, 0).message(), "out.tif: disk full");  // the first error sticks
  EXPECT_EQ(failing.rows_calls(), 2);  // the failing sink's checks catch any call after it
  EXPECT_LE(other.rows_calls(), 1);    // the other sink gets nothing after the failure either
  EXPECT_FALSE(failing.finished());
  EXPECT_FALSE(other.finished());
}

TEST_F(PyramidErrors, BadInfoIsRejected) {
  RecordingSink sink;
  EXPECT_FALSE(
      PyramidBuilder::Create(cache_.get(), Info(0, 10, 1, SampleType::kUint8), {&sink}).ok());
  EXPECT_FALSE(
      PyramidBuilder::Create(cache_.get(), Info(10, 10, 5, SampleType::kUint8), {&sink}).ok());
  PyramidBuilderOptions odd;
  odd.tile_size = 33;
  EXPECT_FALSE(PyramidBuilder::Create(cache_.get(), info_, {&sink}, odd).ok());
}

// A tile sink: checks the tile half of the io/pyramid_sink.h contract (each tile once,
// children before parent), copies each tile through the LevelReader as it is announced and
// releases it at once, as the writers do once they have read a tile.
class TileRecordingSink : public PyramidSink {
 public:
  bool wants_tiles() const override { return true; }
  bool reports_consumption() const override { return true; }
  Status Begin(const PyramidInfo& info, const LevelReader& reader) override {
    reader_ = &reader;
    ts_ = reader.tile_size();
    EXPECT_GT(ts_, 0);
    for (int k = 0; k < info.level_count(); ++k) {
      levels_.emplace_back(info.level_width(k), info.level_height(k), info.bytes_per_pixel());
      const int64_t tx = (info.level_width(k) + ts_ - 1) / ts_;
      const int64_t ty = (info.level_height(k) + ts_ - 1) / ts_;
      seen_.emplace_back(static_cast<size_t>(tx * ty), false);
      tiles_x_.push_back(tx);
    }
    return Status::Ok();
  }
  Status TileReady(int level, int64_t tx, int64_t ty) override {
    Raster& r = levels_[static_cast<size_t>(level)];
    EXPECT_FALSE(seen_[static_cast<size_t>(level)][static_cast<size_t>(ty * tiles_x_[level] + tx)])
        << "level " << level << " tile announced twice";
    seen_[static_cast<size_t>(level)][static_cast<size_t>(ty * tiles_x_[level] + tx)] = true;
    if (level > 0) {
      // The first child; the others are checked by the producer orders of the tests.
      const size_t child = static_cast<size_t>(2 * ty * tiles_x_[level - 1] + 2 * tx);
      EXPECT_TRUE(seen_[static_cast<size_t>(level - 1)][child])
          << "level " << level << " announced before its children";
    }
    const int64_t x = tx * ts_, y = ty * ts_;
    const int64_t w = std::min<int64_t>(ts_, r.w - x), h = std::min<int64_t>(ts_, r.h - y);
    std::vector<std::byte> tile(static_cast<size_t>(w * h * r.bpp));
    Status read = reader_->Read(level, x, y, w, h, tile.data());
    EXPECT_TRUE(read.ok()) << read.message();
    for (int64_t row = 0; row < h; ++row) {
      std::memcpy(r.at(x, y + row), tile.data() + row * w * r.bpp, static_cast<size_t>(w * r.bpp));
    }
    reader_->Release(level, tx, ty);
    return Status::Ok();
  }
  Status Finish() override {
    for (const auto& level : seen_) {
      EXPECT_EQ(std::count(level.begin(), level.end(), false), 0) << "a tile never announced";
    }
    finished_ = true;
    return Status::Ok();
  }
  std::string name() const override { return "tile recording sink"; }
  const std::vector<Raster>& levels() const { return levels_; }
  bool finished() const { return finished_; }

 private:
  const LevelReader* reader_ = nullptr;
  int ts_ = 0;
  std::vector<Raster> levels_;
  std::vector<std::vector<bool>> seen_;
  std::vector<int64_t> tiles_x_;
  bool finished_ = false;
};

// Level-0 tile coordinates of a tiles_x x tiles_y grid in Z order.
std::vector<std::pair<int64_t, int64_t>> ZOrderTiles(int64_t tiles_x, int64_t tiles_y) {
  std::vector<std::pair<int64_t, int64_t>> order;
  int64_t side = 1;
  while (side < std::max(tiles_x, tiles_y)) side *= 2;
  for (int64_t code = 0; code < side * side; ++code) {
    int64_t x = 0, y = 0;
    for (int b = 0; b < 31 && (code >> (2 * b)) != 0; ++b) {
      x |= ((code >> (2 * b)) & 1) << b;
      y |= ((code >> (2 * b + 1)) & 1) << b;
    }
    if (x < tiles_x && y < tiles_y) order.emplace_back(x, y);
  }
  return order;
}

struct TileBuilt {
  std::vector<Raster> levels;
  std::vector<Raster> row_levels;  // from the row sink, when there was one
  TileCacheStats stats;
};

// One tile sink (and optionally a row sink beside it), level 0 from one producer thread.
TileBuilt BuildForTileSink(const PyramidInfo& info, const Raster& base, int ts, int64_t budget,
                           bool z_order, bool with_row_sink) {
  TileCacheOptions options;
  options.budget_bytes = budget;
  options.store.scratch_dir = std::filesystem::temp_directory_path();
  options.store.disk_limit_bytes = -1;
  auto cache = std::move(TileCache::Create(options)).value();
  TileRecordingSink tiles;
  RecordingSink rows(-1, /*consume=*/true);
  std::vector<PyramidSink*> sinks = {&tiles};
  if (with_row_sink) sinks.push_back(&rows);
  PyramidBuilderOptions bo;
  bo.tile_size = ts;
  auto builder = std::move(PyramidBuilder::Create(cache.get(), info, sinks, bo)).value();
  const int64_t tiles_x = builder->tiles_x(0), tiles_y = builder->tiles_y(0);
  std::vector<std::pair<int64_t, int64_t>> order;
  if (z_order) {
    order = ZOrderTiles(tiles_x, tiles_y);
  } else {
    for (int64_t ty = 0; ty < tiles_y; ++ty) {
      for (int64_t tx = 0; tx < tiles_x; ++tx) order.emplace_back(tx, ty);
    }
  }
  EXPECT_EQ(static_cast<int64_t>(order.size()), tiles_x * tiles_y);
  for (const auto& [tx, ty] : order) {
    Status s = builder->AddTile(tx, ty, base.at(tx * ts, ty * ts), base.w * base.bpp);
    EXPECT_TRUE(s.ok()) << s.message();
  }
  Status finished = builder->Finish();
  EXPECT_TRUE(finished.ok()) << finished.message();
  EXPECT_TRUE(tiles.finished());
  TileBuilt built{tiles.levels(), with_row_sink ? rows.levels() : std::vector<Raster>{},
                  cache->stats()};
  return built;
}

TEST(PyramidBuilderTest, TileSinksInZOrderNeedACacheThatDoesNotGrowWithWidth) {
  // Two canvases, one four times as wide. With a tile sink that releases each tile once read
  // and a Z-order producer, the cache's peak is a few tiles per level: the same for both up
  // to the wide one's two extra levels, and far below one tile row of the wide canvas, so
  // nothing spills although the budget could not hold two rows.
  const int ts = 32;
  const PyramidInfo narrow = Info(2048, 512, 3, SampleType::kUint8);
  const PyramidInfo wide = Info(8192, 512, 3, SampleType::kUint8);
  const int64_t tile_bytes = int64_t{ts} * ts * narrow.bytes_per_pixel();
  const int64_t budget = 100 * tile_bytes;  // the wide canvas's tile row is 256 tiles
  const int threads = tbb::this_task_arena::max_concurrency() + 1;
  int64_t peaks[2];
  for (int i = 0; i < 2; ++i) {
    const PyramidInfo& info = i == 0 ? narrow : wide;
    const Raster base = MakeBase(info, 31 + i);
    TileBuilt built = BuildForTileSink(info, base, ts, budget, /*z_order=*/true, false);
    SCOPED_TRACE(built.stats.ToString());
    ExpectSameLevels(built.levels, ReferencePyramid(info, base, true));
    EXPECT_EQ(built.stats.bytes_spilled, 0);
    EXPECT_EQ(built.stats.dirty_evictions, 0);
    peaks[i] = built.stats.peak_bytes;
  }
  std::printf("peak cache: narrow %lld tiles, wide %lld tiles\n",
              static_cast<long long>(peaks[0] / tile_bytes),
              static_cast<long long>(peaks[1] / tile_bytes));
  // Two more levels, each with at most three tiles waiting for a sibling, plus what the
  // threads pin.
  EXPECT_LE(peaks[1], peaks[0] + (2 * 3 + 5 * threads) * tile_bytes);
  EXPECT_LT(peaks[1], 2 * 256 * tile_bytes / 4);
  // The same budget in raster order: a tile row waits for the next one, and that spills.
  const Raster base = MakeBase(wide, 32);
  TileBuilt raster = BuildForTileSink(wide, base, ts, budget, /*z_order=*/false, false);
  ExpectSameLevels(raster.levels, ReferencePyramid(wide, base, true));
  EXPECT_GT(raster.stats.bytes_spilled, 0) << "the budget was meant to be below a tile row";
}

TEST(PyramidBuilderTest, TileAndRowSinksTogetherSeeTheSamePyramid) {
  const PyramidInfo info = Info(333, 210, 4, SampleType::kUint8);
  const Raster base = MakeBase(info, 41);
  for (const bool z_order : {true, false}) {
    TileBuilt built = BuildForTileSink(info, base, 16, int64_t{8} << 20, z_order, true);
    const std::vector<Raster> want = ReferencePyramid(info, base, true);
    ExpectSameLevels(built.levels, want);
    ExpectSameLevels(built.row_levels, want);
  }
}

TEST(PyramidBuilderTest, BudgetHelpersScaleWithThreadsAndWidth) {
  const PyramidInfo info = Info(100000, 100000, 3, SampleType::kUint8);
  const int64_t tile = 256 * 256 * 3;
  EXPECT_EQ(PyramidBuilder::MinimumBudgetBytes(info, 256, 16), 16 * 6 * tile);
  EXPECT_EQ(PyramidBuilder::SuggestedBudgetBytes(info, 256, 16), (4 * 391 + 16 * 6) * tile);
}

}  // namespace
}  // namespace soffit
