// The crack stage as a job: STRUM detection and crack density on one mosaic image (any image
// OpenImageIO reads, pyramidal or flat TIFF included), read tile by tile through the
// ImageCache, in one memory budget. `soffit cracks` and `soffit mosaic` both run it, so the
// standalone command and the pipeline give the same layers for the same mosaic.
//
// Writes into `out_dir` (names fixed, docs/cracks.md):
//   cracks_mask.tif           the crack mask, 1 channel, 255 = crack (deflate)
//   cracks_mask.dzi           the mask as a viewer overlay: RGBA PNG tiles, red where there is
//                             crack, transparent elsewhere, so it can lie over the mosaic
//   crack_density.tif         the density layer (float: share of the window in crack blocks)
//   crack_heatmap.tif/.dzi    the density as colour (viridis), no-data transparent
//   crack_legend.svg/.png     the heatmap's legend and colour bar
//   cracks_canvas.geojson     crack polylines in canvas pixels
//   cracks_surface.geojson    the same in surface metres
//   crack_stats.json/.csv     per span segment: area, crack blocks, cracks per m2, length...
// Every file is written under a temporary name and renamed when complete (the writers' and
// AtomicFile's contract), so a killed job leaves no half-written layer under a final name.
//
// Memory: the budget is split between per-token scratch (a third at most), the ImageCache and
// the tile cache (tools/memory_plan.h); too small a budget is refused with the smallest that
// works. Thread safety: one job at a time per output folder; it limits TBB to `threads`.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/crack/crack_mapper.h"
#include "io/status.h"
#include "tiles/tile_cache.h"
#include "tools/memory_plan.h"

namespace soffit {

struct CrackJobOptions {
  std::filesystem::path model;  // empty: the shipped default (tools/crack/default_model.h)
  int64_t memory_budget = int64_t{1} << 30;
  // What the process already holds resident beyond the fixed overhead when the job starts
  // (ResidentBeyondOverhead, tools/memory_plan.h: another stage's code and heap in the same
  // process), taken off the caches' share of the budget. The outputs do not depend on it.
  int64_t carried_bytes = 0;
  int threads = 0;                  // 0: all cores
  std::filesystem::path scratch;    // spilled tiles; empty: the output folder
  double mm_per_pixel = 0;          // 0: from the input's resolution tags
  double origin_u_m = 0, origin_v_m = 0;  // surface position of canvas pixel (0, 0)
  double threshold = -1;            // < 0: the model's
  double low_threshold = -1;        // < 0: the model's
  int closing = -1;                 // < 0: CrackMaskOptions' default
  int min_extent = -1;              // < 0: CrackMaskOptions' default
  double window_mm = 300;
  double density_max = 0.10;
  double segment_m = 1.0;
  int tile_size = 256;
  bool dzi = true;
  int quality = 85;  // JPEG quality of the heatmap TIFF
};

struct CrackJobReport {
  CrackMapSummary summary;
  std::filesystem::path model;
  std::string classifier;
  double mm_per_pixel = 0;
  double window_mm = 0;
  double density_max = 0;
  MemoryPlan plan;
  int64_t scratch_bytes = 0;
  TileCacheStats cache;
  nlohmann::json stats;  // what crack_stats.json holds
};

// The names of the files the job writes (relative to out_dir), for checkpoints.
std::vector<std::string> CrackJobOutputs(const CrackJobOptions& options);

Result<CrackJobReport> RunCrackJob(const std::filesystem::path& input,
                                   const std::filesystem::path& out_dir,
                                   const CrackJobOptions& options);

// The three summary lines `soffit cracks` prints (cracks, time, memory) to `out`.
void PrintCrackJobSummary(const CrackJobReport& report, std::FILE* out);

}  // namespace soffit
