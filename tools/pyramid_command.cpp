// soffit pyramid IN -o OUT: any image OpenImageIO reads to a pyramidal TIFF and/or Deep Zoom,
// streaming through the ImageCache and the tile cache in bounded memory.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

#include "io/byte_size.h"
#include "io/dzi_writer.h"
#include "io/image_reader.h"
#include "io/progress.h"
#include "io/tiff_tile_reader.h"
#include "tiles/downsample.h"
#include "tiles/pyramid_builder.h"
#include "tiles/tile_cache.h"
#include "tiles/z_order.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/memory_plan.h"
#include "tools/output_options.h"

namespace soffit {
namespace {

struct PyramidArgs {
  std::string input;
  std::string output;
  std::string memory = "512MiB";
  int threads = 0;
  std::string scratch;
  double mm_per_pixel = 0;
  OutputOptions out;
};

// The pyramid's pixel layout for an input: up to RGBA, 16-bit kept where every output can
// store it (not JPEG), anything else as 8-bit.
PyramidInfo ChooseLayout(const ImageInfo& in, const OutputOptions& out, int* channel_end) {
  PyramidInfo info;
  info.width = in.width;
  info.height = in.height;
  if (in.channels >= 4 && in.alpha_channel == 3)
    info.channels = 4;
  else if (in.channels >= 3)
    info.channels = 3;
  else if (in.channels == 2 && in.alpha_channel == 1)
    info.channels = 2;
  else
    info.channels = 1;
  *channel_end = info.channels;
  const bool lossless_tiff = !out.tiff() || out.compression != "jpeg";
  const bool png_dzi = !out.dzi() || out.dzi_format == "png";
  info.sample = in.sample == SampleType::kUint16 && lossless_tiff && png_dzi ? SampleType::kUint16
                                                                             : SampleType::kUint8;
  return info;
}

void RunPyramid(const PyramidArgs& a) {
  CheckOutputOptions(a.out);
  const int64_t budget = ValueOrThrow(ParseByteSize(a.memory, "--memory"));
  const int threads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);

  const std::filesystem::path base = OutputBase(a.output);
  std::error_code ec;
  if (!base.parent_path().empty()) std::filesystem::create_directories(base.parent_path(), ec);
  if (ec) {
    throw StatusError(Status::IoError(base.parent_path().string() +
                                      ": cannot create output folder: " + ec.message()));
  }

  // A tiled TIFF of 256-pixel tiles that libtiff decodes straight into the cache (the fast
  // path below) is described by libtiff too, so OpenImageIO, and the codec module with its
  // libraries (docs/building.md), are never loaded for it; anything else asks OpenImageIO.
  std::unique_ptr<TiffTileReader> probe;
  for (const SampleType sample : {SampleType::kUint8, SampleType::kUint16}) {
    for (const int channels : {3, 1}) {
      if (probe == nullptr) probe = TiffTileReader::Open(a.input, 256, channels, sample);
    }
  }
  // The image cache is sized before the pixel layout is known; a first plan with a typical
  // tile gives it (beside the codec module's fixed cost: the cache is used only once the
  // module is loaded), and the final plan (below) sizes the tile cache.
  MemoryPlan plan = PlanMemory(budget, int64_t{256} * 256 * 4, threads);
  const int64_t image_cache = plan.image_cache;
  ImageReader reader(ImageReaderOptions{image_cache, 256});
  const ImageInfo in = probe != nullptr ? probe->info() : ValueOrThrow(reader.Info(a.input));
  int channel_end = 0;
  PyramidInfo info = ChooseLayout(in, a.out, &channel_end);
  // The probe decodes the tiles straight into the cache (io/tiff_tile_reader.h) when the layout
  // keeps the file's channels and samples; anything else goes through OpenImageIO's ImageCache.
  // The libraries' fixed cost follows (tools/memory_plan.h).
  std::unique_ptr<TiffTileReader> tiff_tiles =
      probe != nullptr && in.channels == info.channels && in.sample == info.sample
          ? std::move(probe)
          : nullptr;
  const int64_t overhead = tiff_tiles != nullptr ? kCoreOverheadBytes : kFixedOverheadBytes;
  info.mm_per_pixel = a.mm_per_pixel;
  // A tiled input is produced in Z order (ZOrder below): with the writers taking tiles, the
  // working set is a few tiles per level whatever the canvas size, so the cache tile stays at
  // 256. An untiled input must be read top to bottom (OpenImageIO decodes it in full-width
  // bands), and a raster-order producer keeps about six tile rows of level 0 in the cache: the
  // rows being read, the row waiting for its pair to be reduced, and the writers' backlog. For
  // those take the largest cache tile whose six rows fit the budget, so a wide image gets
  // shorter tile rows instead of spilling.
  const bool z_order = in.tiled;
  const auto tile_bytes_of = [&](int ts) { return int64_t{ts} * ts * info.bytes_per_pixel(); };
  int cache_tile = 256;
  while (!z_order && cache_tile > 64) {
    const int64_t row = (info.width + cache_tile - 1) / cache_tile * tile_bytes_of(cache_tile);
    if (6 * row <= PlanMemory(budget, tile_bytes_of(cache_tile), threads, overhead).tile_cache) {
      break;
    }
    cache_tile /= 2;
  }
  const int64_t tile_bytes = tile_bytes_of(cache_tile);
  plan = PlanMemory(budget, tile_bytes, threads, overhead);
  const int64_t smallest = MinimumBudget(
      std::max<int64_t>(PyramidBuilder::MinimumBudgetBytes(info, cache_tile, threads), 8 << 20),
      tile_bytes, threads, overhead);
  if (budget < smallest) {
    throw StatusError(Status::Invalid(
        "--memory: " + a.memory + " is too small for " + std::to_string(threads) +
        " threads; give at least " + FormatBytes(static_cast<double>(smallest)) +
        " (of which about " + FormatBytes(overhead) + " is the fixed cost of the libraries)"));
  }

  // The Deep Zoom writer's seam copies (io/dzi_writer.h) replace grid tiles the cache would
  // otherwise hold, so they come out of the tile cache's share: half of it, as long as the
  // cache keeps what the builder needs. At 32768^2 RGB they peak at 25 MiB and the cache at
  // 13 MiB, against 70 MiB of held grid tiles (and 8 MiB spilled) without them.
  const int64_t builder_bytes = PyramidBuilder::MinimumBudgetBytes(info, cache_tile, threads);
  const int64_t staged =
      a.out.dzi() ? std::clamp<int64_t>(plan.tile_cache - builder_bytes, 0, plan.tile_cache / 2)
                  : 0;
  TileCacheOptions cache_options;
  cache_options.budget_bytes = plan.tile_cache - staged;
  cache_options.store.scratch_dir =
      a.scratch.empty() ? base.parent_path() : std::filesystem::path(a.scratch);
  if (cache_options.store.scratch_dir.empty()) cache_options.store.scratch_dir = ".";
  cache_options.store.compression = TileCompression::kZstd;
  std::unique_ptr<TileCache> cache = ValueOrThrow(TileCache::Create(cache_options));

  // With the tiles decoded by libtiff, levels 0 and 1 can be computed again from the input:
  // the Deep Zoom writer then keeps no copy of their seams (io/dzi_writer.h) and decodes
  // those tiles a second time instead, so its seams stop growing with the canvas width but
  // for levels 2 and up. The same decode as the producer's below and the builder's own
  // reduction (Downsample2x2 of the four level-0 tiles under a level-1 tile), so the same
  // pixels.
  struct SourceScratch {
    std::vector<uint8_t> tiles[2][2];
    std::vector<uint8_t> reduced;
  };
  tbb::enumerable_thread_specific<SourceScratch> source_scratch;
  PyramidBuilderOptions builder_options;
  builder_options.tile_size = cache_tile;
  const auto read_source = [&](int level, int64_t x, int64_t y, int64_t w, int64_t h,
                               void* out) -> Status {
    SourceScratch& scratch = source_scratch.local();
    const int64_t bpp = info.bytes_per_pixel();
    const int64_t tx = x / cache_tile, ty = y / cache_tile;
    const uint8_t* tile = nullptr;
    if (level == 0) {
      std::vector<uint8_t>& buf = scratch.tiles[0][0];
      buf.resize(static_cast<size_t>(tiff_tiles->tile_bytes()));
      SOFFIT_RETURN_IF_ERROR(tiff_tiles->ReadTile(tx, ty, buf.data()));
      tile = buf.data();
    } else {
      DownsampleQuad quad;
      quad.src_width = std::min<int64_t>(2 * cache_tile, info.width - 2 * tx * cache_tile);
      quad.src_height = std::min<int64_t>(2 * cache_tile, info.height - 2 * ty * cache_tile);
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          if (dx * cache_tile >= quad.src_width || dy * cache_tile >= quad.src_height) continue;
          std::vector<uint8_t>& buf = scratch.tiles[dy][dx];
          buf.resize(static_cast<size_t>(tiff_tiles->tile_bytes()));
          SOFFIT_RETURN_IF_ERROR(tiff_tiles->ReadTile(2 * tx + dx, 2 * ty + dy, buf.data()));
          quad.src[dy][dx] = reinterpret_cast<const std::byte*>(buf.data());
        }
      }
      DownsampleFormat format;
      format.tile_size = cache_tile;
      format.channels = info.channels;
      format.sample = info.sample;
      format.alpha = builder_options.alpha_weighted && (info.channels == 2 || info.channels == 4);
      scratch.reduced.resize(static_cast<size_t>(tile_bytes));
      const int row0 = static_cast<int>(y - ty * cache_tile);
      Downsample2x2(quad, format, reinterpret_cast<std::byte*>(scratch.reduced.data()), row0,
                    row0 + static_cast<int>(h));
      tile = scratch.reduced.data();
    }
    for (int64_t row = 0; row < h; ++row) {
      std::memcpy(static_cast<uint8_t*>(out) + row * w * bpp,
                  tile + ((y - ty * cache_tile + row) * cache_tile + (x - tx * cache_tile)) * bpp,
                  static_cast<size_t>(w * bpp));
    }
    return Status::Ok();
  };
  std::vector<std::unique_ptr<PyramidSink>> sinks = MakeSinks(base, a.out, staged);
  std::vector<PyramidSink*> sink_ptrs;
  for (auto& s : sinks) {
    sink_ptrs.push_back(s.get());
    if (auto* dzi = dynamic_cast<DziWriter*>(s.get()); dzi != nullptr && tiff_tiles != nullptr) {
      dzi->SetSourceReader(read_source, 2);
    }
  }

  const auto start = std::chrono::steady_clock::now();
  // Progress counts level-0 tiles: what the user waits on; reductions follow close behind.
  const int64_t tiles_x = (info.width + cache_tile - 1) / cache_tile;
  const int64_t tiles_y = (info.height + cache_tile - 1) / cache_tile;
  Progress progress("pyramid", tiles_x * tiles_y, "tiles");
  std::unique_ptr<PyramidBuilder> builder =
      ValueOrThrow(PyramidBuilder::Create(cache.get(), info, sink_ptrs, builder_options));

  // A fixed token count bounds the tiles in flight (and so the read buffers). Z order: every
  // 4 tiles the producer waits until the writers' backlog is at most 4 tiles per thread:
  // enough to keep every thread encoding (the writers run 2 tokens per thread), and no more,
  // because every backlogged tile is resident. A backlog of a quarter of the tile cache, as
  // before, bought no throughput and cost 16 MiB of peak RSS at --memory 256MiB
  // (docs/tile-cache.md, "Measured"). Raster order (untiled inputs, so each band is decoded
  // once): before each tile row the producer waits until the writers are at most a third of
  // the tile cache behind, so their backlog never spills.
  tbb::enumerable_thread_specific<std::vector<uint8_t>> buffers;
  int64_t next = 0;
  const int64_t total = tiles_x * tiles_y;
  ZOrder z(tiles_x, tiles_y);
  const int64_t max_backlog = int64_t{4} * threads;
  const int64_t row_bytes = tiles_x * tile_bytes;
  // At least two of the tallest bands a writer consumes at once (its tile plus overlap), or
  // the wait could never end: a writer consumes nothing until a whole band of its is ready.
  const int64_t writer_band =
      std::max<int64_t>(a.out.tiff() ? a.out.tile_size : 0,
                        a.out.dzi() ? a.out.dzi_tile_size + 2 * a.out.dzi_overlap : 0);
  const int64_t pending_rows = std::max({int64_t{2} * cache_tile, 2 * writer_band + cache_tile,
                                         plan.tile_cache / row_bytes / 3 * cache_tile});
  tbb::parallel_pipeline(
      static_cast<size_t>(2 * threads),
      tbb::make_filter<void, int64_t>(tbb::filter_mode::serial_in_order,
                                      [&](tbb::flow_control& fc) -> int64_t {
                                        if (next >= total) {
                                          fc.stop();
                                          return 0;
                                        }
                                        if (z_order) {
                                          if (next % 4 == 0) {
                                            ThrowIfError(builder->WaitForTileSinks(max_backlog));
                                          }
                                          ++next;
                                          return z.Next();
                                        }
                                        if (next % tiles_x == 0) {
                                          ThrowIfError(builder->WaitForSinks(pending_rows));
                                        }
                                        return next++;
                                      }) &
          tbb::make_filter<int64_t, void>(tbb::filter_mode::parallel, [&](int64_t index) {
            const int64_t tx = index % tiles_x, ty = index / tiles_x;
            const int64_t x = tx * cache_tile, y = ty * cache_tile;
            const int64_t w = std::min<int64_t>(cache_tile, info.width - x);
            const int64_t h = std::min<int64_t>(cache_tile, info.height - y);
            if (tiff_tiles != nullptr) {
              if (w == cache_tile && h == cache_tile) {
                {
                  TileHandle tile =
                      ValueOrThrow(builder->level0().AcquireTile(tx, ty, TileAccess::kOverwrite));
                  ThrowIfError(tiff_tiles->ReadTile(tx, ty, tile.mutable_data()));
                }
                ThrowIfError(builder->TileDone(tx, ty));
              } else {
                // An edge tile is stored whole in the file: keep the part inside the image.
                std::vector<uint8_t>& buf = buffers.local();
                buf.resize(static_cast<size_t>(tiff_tiles->tile_bytes()));
                ThrowIfError(tiff_tiles->ReadTile(tx, ty, buf.data()));
                ThrowIfError(builder->AddTile(tx, ty, buf.data(),
                                              int64_t{cache_tile} * info.bytes_per_pixel()));
              }
            } else if (w == cache_tile && h == cache_tile) {
              // A whole tile is decoded straight into the cache: one copy of every pixel
              // fewer than through a buffer and AddTile.
              {
                TileHandle tile =
                    ValueOrThrow(builder->level0().AcquireTile(tx, ty, TileAccess::kOverwrite));
                ThrowIfError(reader.Read(a.input, x, y, w, h, 0, channel_end, info.sample,
                                         tile.mutable_data()));
              }
              ThrowIfError(builder->TileDone(tx, ty));
            } else {
              std::vector<uint8_t>& buf = buffers.local();
              buf.resize(static_cast<size_t>(w * h * info.bytes_per_pixel()));
              ThrowIfError(
                  reader.Read(a.input, x, y, w, h, 0, channel_end, info.sample, buf.data()));
              ThrowIfError(builder->AddTile(tx, ty, buf.data()));
            }
            progress.Advance();
          }));
  ThrowIfError(builder->Finish());
  progress.Finish();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const TileCacheStats stats = cache->stats();
  std::printf("pyramid  %lld x %lld px, %d channel(s), %d levels, %.1f megapixels/s\n",
              static_cast<long long>(info.width), static_cast<long long>(info.height),
              info.channels, info.level_count(), info.width * info.height / 1e6 / seconds);
  for (const auto& s : sinks) std::printf("wrote    %s\n", s->name().c_str());
  std::printf(
      "memory   tile cache peak %s of %s, spilled %s, image cache %s",
      FormatBytes(static_cast<double>(stats.peak_bytes)).c_str(),
      FormatBytes(static_cast<double>(cache_options.budget_bytes)).c_str(),
      FormatBytes(static_cast<double>(stats.bytes_spilled)).c_str(),
      tiff_tiles != nullptr ? "not used" : FormatBytes(static_cast<double>(image_cache)).c_str());
  for (const auto& s : sinks) {
    if (const auto* dzi = dynamic_cast<const DziWriter*>(s.get()); dzi != nullptr) {
      std::printf(", Deep Zoom seams peak %s of %s",
                  FormatBytes(static_cast<double>(dzi->peak_staged_bytes())).c_str(),
                  FormatBytes(static_cast<double>(staged)).c_str());
    }
  }
  std::printf("\n");
}

}  // namespace

void AddPyramidCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "pyramid", "Turn any large image into a pyramidal TIFF and/or Deep Zoom, in bounded memory");
  auto args = std::make_shared<PyramidArgs>();
  cmd->add_option("IN", args->input, "Input image (TIFF, BigTIFF, JPEG, PNG, EXR, ...)")
      ->required();
  cmd->add_option("-o,--output", args->output, "Output base path: writes OUT.tif and/or OUT.dzi")
      ->required();
  cmd->add_option("--memory", args->memory, "Memory budget for the whole run, e.g. 256MiB, 2GiB")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--scratch", args->scratch,
                  "Folder for spilled tiles (default: the output's folder)");
  cmd->add_option("--mm-per-pixel", args->mm_per_pixel,
                  "Ground sample distance, written as TIFF resolution tags")
      ->check(CLI::NonNegativeNumber);
  AddOutputOptions(cmd, &args->out);
  cmd->callback([args, exit_code] {
    RunPyramid(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
