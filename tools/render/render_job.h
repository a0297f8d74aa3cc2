// RunRenderJob: `soffit render` as a call. An aligned survey to a pyramidal TIFF and/or Deep
// Zoom of the whole canvas, tile by tile, in bounded memory (docs/rendering.md).
//
// Stages: footprint index -> photometric model (estimated once, or reused from
// BASE.photometric.json) -> every canvas tile rendered by TileRenderer (engine/render/) in a
// tbb::parallel_pipeline with a fixed token count, raster order, each finished tile handed
// to the PyramidBuilder (tiles/pyramid_builder.h), which streams every level to the writers
// (io/tiff_pyramid_writer.h, io/dzi_writer.h). Tiles no image touches are added as all-zero
// (alpha 0: no data), costing no reads and no scratch disk.
//
// Memory: one budget for the run (`memory_budget`), split by PlanRenderMemory into the fixed
// overhead of the libraries, the graph-cut label layer (when asked for), the per-thread render
// scratch, OpenImageIO's ImageCache (the
// sources) and the TileCache (the pyramid), so peak RSS stays near the budget whatever the
// canvas size. The report gives each part's planned size and measured peak.
//
// Outputs are atomic: the writers and the JSON files appear whole under their names or not at
// all. Thread safety: one job at a time per process (it sets TBB's global thread limit).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/align/alignment.h"
#include "engine/render/graph_cut_seams.h"
#include "engine/render/photometric.h"
#include "engine/render/tile_warper.h"
#include "io/status.h"
#include "io/survey.h"
#include "tiles/tile_cache.h"
#include "tools/memory_plan.h"
#include "tools/output_options.h"

namespace soffit {

struct RenderJobOptions {
  std::string alignment_name = "alignment.json";  // how errors name the alignment
  std::filesystem::path output;  // base path: BASE.tif, BASE.dzi, BASE.photometric.json, ...
  OutputOptions out;             // formats; out.tile_size is also the render tile size
  int threads = 0;               // 0: all cores
  int tokens = 0;                // tiles in flight (a memory bound); 0: 2 x threads
  int64_t memory_budget = int64_t{512} << 20;
  // What the process already holds resident beyond the fixed overhead (ResidentBeyondOverhead,
  // tools/memory_plan.h: an earlier stage's code and heap in the same process), taken off the
  // caches and, if need be, the threads. The pixels do not depend on it: the photometric
  // solve's point cap is planned on the budget alone.
  int64_t carried_bytes = 0;
  // > 0: replace the planned size of that cache (tests, benchmarks); the rest of the plan
  // is unchanged.
  int64_t image_cache_bytes = 0;
  int64_t tile_cache_bytes = 0;
  std::filesystem::path scratch_dir;  // spilled tiles; default: the output's folder
  Interpolation interpolation = Interpolation::kBilinear;
  bool mip_prefilter = true;
  int bands = -1;                    // blend bands; < 0: from the overlap width
  // Seams: "nearest" (the nearest-feature rule) or "graphcut" (minimum cuts on a reduced
  // canvas, engine/render/graph_cut_seams.h, with `graph_cut`'s scale and weights).
  std::string seams = "nearest";
  GraphCutSeamOptions graph_cut;
  std::string photometric = "auto";  // auto (reuse when it matches), estimate, off
  PhotometricOptions photometric_options;
  bool write_report = true;  // BASE.render.json
  // Non-empty: finished tiles are journalled there (tools/render/tile_journal.h), and a
  // journal left by a killed run with the same fingerprint is resumed from. The job adds the
  // tile size, canvas and photometric model to `journal_fingerprint`, which the caller sets
  // from everything else the tiles depend on (the alignment, the survey's images).
  std::filesystem::path journal;
  uint64_t journal_fingerprint = 0;
};

// How the budget is divided (on top of MemoryPlan's fixed overhead and writer scratch).
struct RenderMemoryPlan {
  MemoryPlan base;             // total, image_cache, tile_cache, scratch (pyramid side)
  int64_t render_scratch = 0;  // all threads' TileRenderer scratch
  int64_t minimum_budget = 0;  // the smallest budget this plan works with
};

struct RenderJobReport {
  int64_t canvas_width = 0, canvas_height = 0;
  int tile_size = 0;
  int threads = 0;
  int tokens = 0;
  int64_t tiles = 0, tiles_rendered = 0, tiles_empty = 0;
  int64_t tiles_resumed = 0;  // taken from the journal of an interrupted run
  int max_layers = 0;  // images blended into one tile, at most
  std::string blender;
  int bands = 0;
  int bands_requested = -1;
  double overlap_px = 0;  // the overlap width the automatic band count is chosen from
  std::string interpolation;
  std::string seams;                 // "nearest" or "graphcut"
  GraphCutSeamSummary graph_cut;     // graphcut only
  int prefilter_fallbacks = 0;
  std::string photometric;  // "estimated", "reused" or "off"
  std::filesystem::path photometric_file;
  PhotometricSummary photometric_summary;
  RenderMemoryPlan plan;
  TileCacheStats tile_cache;
  int64_t image_cache_budget = 0;
  int64_t image_cache_peak = 0;  // the ImageCache's bytes, sampled after every tile
  int64_t peak_rss_bytes = 0;    // of the whole process
  double seconds = 0;
  std::vector<std::string> outputs;

  std::string ToJson() const;
};

// Splits `budget` for a canvas `canvas_width` pixels wide rendered in tiles of `tile_size`
// with `threads` threads, `render_scratch_per_thread` bytes of TileRenderer scratch each, and
// writers allowed to lag `writer_backlog_rows` rows behind. Fails (naming --memory) when the
// budget is below the plan's minimum.
Result<RenderMemoryPlan> PlanRenderMemory(int64_t budget, int64_t canvas_width, int tile_size,
                                          int threads, int64_t render_scratch_per_thread,
                                          int64_t writer_backlog_rows);

// Checks that `alignment` is an alignment of `survey` (same images, same paths, cameras in
// range); errors name the alignment's field.
Status CheckAlignmentMatchesSurvey(const Alignment& alignment, const Survey& survey,
                                   const std::string& alignment_name);

Result<RenderJobReport> RunRenderJob(const Survey& survey, const Alignment& alignment,
                                     const RenderJobOptions& options);

}  // namespace soffit
