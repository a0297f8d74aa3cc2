#include "tools/render/render_job.h"

#include <malloc.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>

#include "engine/render/footprint_index.h"
#include "engine/render/photometric_json.h"
#include "engine/render/region_blender.h"
#include "engine/render/tile_renderer.h"
#include "io/atomic_file.h"
#include "io/byte_size.h"
#include "io/image_reader.h"
#include "io/process_memory.h"
#include "io/progress.h"
#include "tiles/pyramid_builder.h"
#include "tiles/raster_tile_loop.h"
#include "tools/command_util.h"
#include "tools/mosaic/checkpoint.h"
#include "tools/render/tile_journal.h"

namespace soffit {
namespace {

// OpenImageIO raises any ImageCache budget below 10 MB to 10 MB.
constexpr int64_t kImageCacheFloor = int64_t{10} << 20;

PyramidInfo CanvasPyramidInfo(int64_t width, int64_t height) {
  PyramidInfo info;
  info.width = width;
  info.height = height;
  info.channels = 4;  // RGBA: alpha 0 is no data, which the reductions and writers honour
  info.sample = SampleType::kUint8;
  return info;
}

void UpdateMax(std::atomic<int64_t>* m, int64_t v) {
  int64_t cur = m->load(std::memory_order_relaxed);
  while (v > cur && !m->compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
}

}  // namespace

Result<RenderMemoryPlan> PlanRenderMemory(int64_t budget, int64_t canvas_width, int tile_size,
                                          int threads, int64_t render_scratch_per_thread,
                                          int64_t writer_backlog_rows) {
  RenderMemoryPlan p;
  const PyramidInfo info = CanvasPyramidInfo(canvas_width, 1);
  const int64_t tile_bytes = int64_t{tile_size} * tile_size * info.bytes_per_pixel();
  p.render_scratch = render_scratch_per_thread * std::max(threads, 1);
  const int64_t builder_min = PyramidBuilder::MinimumBudgetBytes(info, tile_size, threads);
  // The smallest budget: what MinimumBudget asks for a tile cache that holds the builder's
  // pinned tiles and the ImageCache's floor together (PlanMemory gives them 2/3 of what is
  // free, in the ratio we re-divide below), plus the render scratch.
  p.minimum_budget =
      MinimumBudget(builder_min + kImageCacheFloor, tile_bytes, threads) + p.render_scratch;
  if (budget < p.minimum_budget) {
    return Status::Invalid("--memory: " + FormatBytes(static_cast<double>(budget)) +
                           " is too small for " + std::to_string(threads) + " threads and " +
                           std::to_string(tile_size) + "-pixel tiles; give at least " +
                           FormatBytes(static_cast<double>(p.minimum_budget)) + " (of which " +
                           FormatBytes(static_cast<double>(kFixedOverheadBytes)) +
                           " is the fixed cost of the libraries)");
  }
  p.base = PlanMemory(budget - p.render_scratch, tile_bytes, threads);
  p.base.total = budget;
  // The pyramid needs about four tile rows of level 0, plus the rows the writers may lag
  // behind, to never spill; rendering reads sources at every tile, so whatever the pyramid
  // does not need goes to the ImageCache. When the pool cannot hold both, the ImageCache
  // comes first and the tile cache gets at most a quarter: a spilled tile costs one zstd
  // round trip through the scratch file, but a source band evicted from the ImageCache is
  // decoded again, from the top of the file for a JPEG. (On the large preset's canvas at 512 MiB,
  // halving the pool between them made the render 1.8 times slower than a budget that held
  // the sources; the spills cost nothing measurable. docs/rendering.md, "Memory".)
  const int64_t pool = p.base.image_cache + p.base.tile_cache;
  const int64_t suggested = PyramidBuilder::SuggestedBudgetBytes(info, tile_size, threads) +
                            writer_backlog_rows * canvas_width * info.bytes_per_pixel();
  p.base.tile_cache = std::clamp(suggested, builder_min, std::max(builder_min, pool / 4));
  p.base.image_cache = std::max(kImageCacheFloor, pool - p.base.tile_cache);
  return p;
}

Status CheckAlignmentMatchesSurvey(const Alignment& a, const Survey& s, const std::string& name) {
  if (a.images.size() != s.images.size()) {
    return Status::Invalid(name + ": images: " + std::to_string(a.images.size()) +
                           " images, but the survey has " + std::to_string(s.images.size()) +
                           " (an alignment of another survey?)");
  }
  for (size_t i = 0; i < a.images.size(); ++i) {
    const AlignedImage& im = a.images[i];
    const std::string where = name + ": images[" + std::to_string(i) + "]";
    if (im.path != s.images[i].path) {
      return Status::Invalid(where + ".path: \"" + im.path + "\" is not the survey's image " +
                             std::to_string(i) + " (\"" + s.images[i].path +
                             "\"; an alignment of another survey?)");
    }
    if (im.camera < 0 || im.camera >= static_cast<int>(s.cameras.size())) {
      return Status::Invalid(where + ".camera: camera " + std::to_string(im.camera) +
                             " is not in the survey (" + std::to_string(s.cameras.size()) +
                             " cameras)");
    }
  }
  for (size_t i = 0; i < a.lenses.size(); ++i) {
    if (a.lenses[i].camera >= static_cast<int>(s.cameras.size())) {
      return Status::Invalid(name + ": lenses[" + std::to_string(i) + "].camera: camera " +
                             std::to_string(a.lenses[i].camera) + " is not in the survey (" +
                             std::to_string(s.cameras.size()) + " cameras)");
    }
  }
  return Status::Ok();
}

std::string RenderJobReport::ToJson() const {
  using J = nlohmann::ordered_json;
  const TileCacheStats& t = tile_cache;
  J doc = {{"format", "soffit-render-report"},
           {"version", 1},
           {"canvas", {{"width", canvas_width}, {"height", canvas_height}}},
           {"tile_size", tile_size},
           {"threads", threads},
           {"tokens", tokens},
           {"tiles",
            {{"total", tiles},
             {"rendered", tiles_rendered},
             {"empty", tiles_empty},
             {"resumed", tiles_resumed}}},
           {"max_layers", max_layers},
           {"blender", blender},
           {"bands", bands},
           {"bands_requested", bands_requested},
           {"overlap_px", overlap_px},
           {"interpolation", interpolation},
           {"seams",
            seams == "graphcut"
                ? J{{"rule", seams},
                    {"scale", graph_cut.scale},
                    {"cells", {graph_cut.cells_x, graph_cut.cells_y}},
                    {"pairs", graph_cut.pairs},
                    {"pairs_cut", graph_cut.pairs_cut},
                    {"free_cells", graph_cut.free_cells},
                    {"relabels", graph_cut.relabels},
                    {"label_bytes", graph_cut.label_bytes},
                    {"seconds", graph_cut.seconds}}
                : J{{"rule", seams}}},
           {"prefilter_fallbacks", prefilter_fallbacks},
           {"photometric",
            {{"mode", photometric},
             {"file", photometric_file.string()},
             {"pairs", photometric_summary.pairs},
             {"points", photometric_summary.points},
             {"rms_log_ratio_before", photometric_summary.rms_before},
             {"rms_log_ratio_after", photometric_summary.rms_after}}},
           {"memory",
            {{"budget", plan.base.total},
             {"minimum_budget", plan.minimum_budget},
             {"fixed_overhead", kFixedOverheadBytes},
             {"render_scratch", plan.render_scratch},
             {"seam_labels", graph_cut.label_bytes},
             {"writer_scratch", plan.base.scratch},
             {"image_cache_budget", image_cache_budget},
             {"image_cache_peak", image_cache_peak},
             {"tile_cache_budget", t.budget_bytes},
             {"tile_cache_peak", t.peak_bytes},
             {"tile_cache_overshoots", t.overshoots},
             {"tile_cache_spilled", t.bytes_spilled},
             {"tile_cache_reread", t.bytes_reread},
             {"peak_rss", peak_rss_bytes}}},
           {"seconds", seconds},
           {"outputs", outputs}};
  return doc.dump(1) + "\n";
}

namespace {

// The stored photometric model's bytes: the tiles depend on it, so the journal's fingerprint
// does. Estimated or reused, the file is the same (it is written once, then only read).
std::string SavedPhotometricText(const std::filesystem::path& base) {
  std::filesystem::path pfile = base;
  pfile += ".photometric.json";
  Result<std::string> text = ReadSmallFile(pfile);
  return text.ok() ? *text : std::string("none");
}

}  // namespace

Result<RenderJobReport> RunRenderJob(const Survey& survey, const Alignment& alignment,
                                     const RenderJobOptions& o) {
  try {
    const auto start = std::chrono::steady_clock::now();
    RenderJobReport report;
    const std::string& aname = o.alignment_name;
    SOFFIT_RETURN_IF_ERROR(CheckAlignmentMatchesSurvey(alignment, survey, aname));
    // The cameras canvas_from_image was solved with: a pose-less alignment's estimated lens.
    const std::vector<Camera> cameras = AlignedCameras(alignment, survey.cameras);
    CheckOutputOptions(o.out);
    const int ts = o.out.tile_size;
    if (ts < 16 || ts > 4096 || ts % 16 != 0) {
      return Status::Invalid("--tile-size: must be a multiple of 16 in [16, 4096], got " +
                             std::to_string(ts));
    }
    int threads = o.threads > 0 ? o.threads : tbb::info::default_concurrency();
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    report.tile_size = ts;
    const CanvasGeometry& canvas = alignment.canvas;
    report.canvas_width = canvas.width;
    report.canvas_height = canvas.height;

    std::vector<std::filesystem::path> files;
    int64_t largest_source = 1;
    for (const SurveyImage& im : survey.images) {
      files.push_back(im.file);
      const Camera& c = cameras[static_cast<size_t>(im.camera)];
      largest_source = std::max<int64_t>(largest_source, int64_t{c.width} * c.height);
    }
    Result<FootprintIndex> index_or = FootprintIndex::Build(alignment, cameras);
    if (!index_or.ok()) return Status::Invalid(aname + ": " + index_or.status().message());
    const FootprintIndex index = std::move(index_or).value();

    // The overlap a seam has to blend across: a low percentile of the neighbours' overlap
    // widths, so the narrow (side) overlaps, not the generous ones, set the band count.
    const std::vector<double> overlaps = index.OverlapWidths();
    report.overlap_px = overlaps.empty() ? 0 : overlaps[overlaps.size() / 10];
    std::unique_ptr<RegionBlender> blender = MakeRegionBlender(o.bands, report.overlap_px);
    report.blender = blender->name();
    report.bands = blender->bands();
    report.bands_requested = o.bands;
    if (o.seams != "nearest" && o.seams != "graphcut") {
      return Status::Invalid("--seams: expected nearest or graphcut, got \"" + o.seams + "\"");
    }
    report.seams = o.seams;
    int seam_scale = 0;
    int64_t label_budget = 0;  // the label layer's most, taken from the budget up front
    if (o.seams == "graphcut") {
      const Status s = o.graph_cut.Check();
      if (!s.ok()) return Status::Invalid("--seams graphcut: " + s.message());
      seam_scale = o.graph_cut.scale > 0 ? o.graph_cut.scale
                                         : AutoSeamScale(report.overlap_px, canvas.width,
                                                         canvas.height, o.graph_cut);
      label_budget = SeamLabels::MaxBytes(canvas.width, canvas.height, seam_scale);
    }
    // The most images one tile's blend region touches, and the regions' shapes (tiles cut short
    // at the canvas's right and bottom edges are off the 2^bands grid and take the full halo,
    // the others the smaller aligned one): what the per-thread scratch must hold.
    std::vector<std::pair<int64_t, int64_t>> region_shapes;
    {
      std::vector<int> near;
      const int64_t tx = (canvas.width + ts - 1) / ts, ty = (canvas.height + ts - 1) / ts;
      for (int64_t t = 0; t < tx * ty; ++t) {
        const int64_t x = (t % tx) * ts, y = (t / tx) * ts;
        const PixelRect tile{x, y, std::min<int64_t>(ts, canvas.width - x),
                             std::min<int64_t>(ts, canvas.height - y)};
        const PixelRect region = TileRenderer::BlendRegion(*blender, tile);
        index.Query(region, &near);
        report.max_layers = std::max(report.max_layers, static_cast<int>(near.size()));
        const std::pair<int64_t, int64_t> shape{region.width, region.height};
        if (std::find(region_shapes.begin(), region_shapes.end(), shape) == region_shapes.end()) {
          region_shapes.push_back(shape);
        }
      }
    }
    int64_t per_thread = 0;
    for (const auto& [w, h] : region_shapes) {
      per_thread = std::max(per_thread, TileRenderer::ScratchBytes(
                                            *blender, PixelRect{0, 0, w, h}, ts,
                                            std::max(report.max_layers, 1), largest_source));
    }
    per_thread += int64_t{ts} * ts * 4;  // the tile's RGBA buffer
    // How far the writers may lag (see the pipeline below): at least two of their tallest
    // bands (a writer consumes nothing until a whole band is ready) and one tile row.
    const int64_t writer_band =
        std::max<int64_t>(o.out.tiff() ? o.out.tile_size : 0,
                          o.out.dzi() ? o.out.dzi_tile_size + 2 * o.out.dzi_overlap : 0);
    const int64_t backlog_rows = 2 * writer_band + ts;
    // Each thread holds a blend region's worth of scratch. When the thread count was left to
    // us and the budget cannot hold all of them, render on fewer threads (slower, same
    // pixels) rather than refuse: a laptop's budget should still get its mosaic.
    const int threads_wanted = threads;
    // The plan on the budget alone fixes the threads and what the pixels depend on (the
    // photometric point cap below), so a render resumed in a fresh process gives the same
    // ones; the caches stand beside what the process already holds, where that still fits.
    Result<RenderMemoryPlan> nominal = PlanRenderMemory(o.memory_budget - label_budget, canvas.width,
                                                       ts, threads, per_thread, backlog_rows);
    while (!nominal.ok() && o.threads <= 0 && threads > 1) {
      --threads;
      nominal = PlanRenderMemory(o.memory_budget - label_budget, canvas.width, ts, threads,
                                 per_thread, backlog_rows);
    }
    if (!nominal.ok()) return nominal.status();
    const int64_t nominal_image_cache =
        o.image_cache_bytes > 0 ? o.image_cache_bytes : nominal->base.image_cache;
    Result<RenderMemoryPlan> plan_or = nominal;
    if (o.carried_bytes > 0) {
      Result<RenderMemoryPlan> carried =
          PlanRenderMemory(o.memory_budget - label_budget - o.carried_bytes, canvas.width, ts,
                           threads, per_thread, backlog_rows);
      if (carried.ok()) plan_or = std::move(carried);
    }
    std::optional<tbb::global_control> fewer;
    if (threads < threads_wanted) {
      fewer.emplace(tbb::global_control::max_allowed_parallelism, threads);
      std::fprintf(stderr,
                   "render: --memory %s holds the blend scratch of %d of %d threads; rendering "
                   "on %d (give more memory for all)\n",
                   FormatBytes(static_cast<double>(o.memory_budget)).c_str(), threads,
                   threads_wanted, threads);
    }
    const int tokens = o.tokens > 0 ? o.tokens : 2 * threads;
    report.threads = threads;
    report.tokens = tokens;
    report.plan = *plan_or;
    report.plan.base.total = o.memory_budget;
    report.plan.minimum_budget += label_budget;
    if (o.image_cache_bytes > 0) report.plan.base.image_cache = o.image_cache_bytes;
    if (o.tile_cache_bytes > 0) report.plan.base.tile_cache = o.tile_cache_bytes;
    report.image_cache_budget = report.plan.base.image_cache;
    if (!Progress::quiet()) {
      // The plan up front: a long render should say at once what it will hold.
      std::fprintf(stderr,
                   "render: %lld x %lld px, %d thread(s), up to %d images per tile, %s of blend "
                   "scratch per thread, %s budget\n",
                   static_cast<long long>(canvas.width), static_cast<long long>(canvas.height),
                   threads, report.max_layers, FormatBytes(static_cast<double>(per_thread)).c_str(),
                   FormatBytes(static_cast<double>(o.memory_budget)).c_str());
    }

    ImageReaderOptions reader_options;
    reader_options.cache_bytes = report.plan.base.image_cache;
    reader_options.automip = o.mip_prefilter;
    ImageReader reader(reader_options);

    const std::filesystem::path base = o.output;
    std::error_code ec;
    if (!base.parent_path().empty()) std::filesystem::create_directories(base.parent_path(), ec);
    if (ec) {
      return Status::IoError(base.parent_path().string() +
                             ": cannot create output folder: " + ec.message());
    }

    // Photometric model: reuse a stored one that was estimated from exactly these inputs.
    PhotometricModel photometric = PhotometricModel::Identity(
        static_cast<int>(cameras.size()), static_cast<int>(alignment.images.size()));
    const PhotometricInputs pin{&alignment, &cameras, &files, &index, &reader};
    report.photometric = "off";
    if (o.photometric != "off") {
      if (o.photometric != "auto" && o.photometric != "estimate") {
        return Status::Invalid("--photometric: expected auto, estimate or off, got \"" +
                               o.photometric + "\"");
      }
      std::filesystem::path pfile = base;
      pfile += ".photometric.json";
      report.photometric_file = pfile;
      PhotometricOptions po = o.photometric_options;
      if (o.memory_budget > 0 && po.max_points == 0) {
        // The solve holds about kPhotometricBytesPerPoint per overlap point: cap the points so
        // it fits beside the overhead, the thumbnails and the ImageCache, which the thumbnails
        // filled and which keeps its tiles for the render. (A small budget may so give
        // slightly different gains than a large one; the fingerprint records the cap.) Without
        // the ImageCache in it the large preset's solve peaked at 526 MiB under 512 MiB.
        const int64_t thumbs = static_cast<int64_t>(index.footprints().size()) * 3 * 4 *
                               po.thumbnail_cells * po.thumbnail_cells * 3 / 4;
        po.max_points = std::max<int64_t>(
            1, (o.memory_budget - kFixedOverheadBytes - nominal_image_cache - thumbs) /
                   kPhotometricBytesPerPoint);
      }
      const std::string fingerprint = PhotometricFingerprint(pin, po);
      bool reused = false;
      if (o.photometric == "auto" && std::filesystem::exists(pfile, ec)) {
        Result<StoredPhotometric> stored =
            LoadPhotometric(pfile, static_cast<int>(alignment.images.size()),
                            static_cast<int>(cameras.size()));
        if (stored.ok() && stored->fingerprint == fingerprint) {
          photometric = stored->model;
          report.photometric_summary = stored->summary;
          reused = true;
        }
      }
      if (reused) {
        report.photometric = "reused";
      } else {
        StoredPhotometric stored;
        stored.fingerprint = fingerprint;
        Progress progress("exposure", static_cast<int64_t>(index.footprints().size()), "images");
        PhotometricInputs with_progress = pin;
        with_progress.progress = &progress;
        Result<PhotometricModel> est = EstimatePhotometric(with_progress, po, &stored.summary);
        if (!est.ok()) return est.status();
        progress.Finish();
        // The solve's many small blocks were freed; give their pages back before rendering.
        malloc_trim(0);
        stored.model = std::move(est).value();
        SOFFIT_RETURN_IF_ERROR(SavePhotometric(stored, alignment, cameras, pfile));
        photometric = stored.model;
        report.photometric_summary = stored.summary;
        report.photometric = "estimated";
      }
    }

    TileWarperOptions warp_options;
    warp_options.interpolation = o.interpolation;
    warp_options.mip_prefilter = o.mip_prefilter;
    report.interpolation = InterpolationName(o.interpolation);
    Result<std::unique_ptr<TileWarper>> warper_or =
        TileWarper::Create(alignment, cameras, files, &reader,
                           report.photometric == "off" ? nullptr : &photometric, warp_options);
    if (!warper_or.ok()) return warper_or.status();
    const std::unique_ptr<TileWarper> warper = std::move(warper_or).value();
    report.prefilter_fallbacks = warper->prefilter_fallbacks();
    // Graph-cut seams: the label layer, once, from the images warped onto the reduced canvas
    // (their MIP levels for that scale) with the same photometric correction.
    SeamLabels labels;
    if (o.seams == "graphcut") {
      // One warper per scale the finder asks for (its own and half of it), made on first use.
      std::vector<std::pair<int, std::unique_ptr<TileWarper>>> reduced;
      TileWarper::Scratch warp_scratch;
      const ReducedWarp warp = [&](int image, int scale, const PixelRect& cells,
                                   WarpedLayer* out) -> Status {
        auto it = std::find_if(reduced.begin(), reduced.end(),
                               [&](const auto& r) { return r.first == scale; });
        if (it == reduced.end()) {
          Result<std::unique_ptr<TileWarper>> made =
              TileWarper::Create(ScaledAlignment(alignment, scale), cameras, files,
                                 &reader, report.photometric == "off" ? nullptr : &photometric,
                                 warp_options);
          if (!made.ok()) return made.status();
          reduced.emplace_back(scale, std::move(made).value());
          it = reduced.end() - 1;
        }
        return it->second->Warp(image, cells, &warp_scratch, out);
      };
      Result<SeamLabels> labels_or = FindGraphCutSeams(alignment, cameras, seam_scale,
                                                       warp, o.graph_cut, &report.graph_cut);
      if (!labels_or.ok()) return labels_or.status();
      labels = std::move(labels_or).value();
    }
    const TileRenderer renderer(&index, warper.get(), blender.get(),
                                o.seams == "graphcut" ? &labels : nullptr);

    TileCacheOptions cache_options;
    cache_options.budget_bytes = report.plan.base.tile_cache;
    cache_options.store.scratch_dir = o.scratch_dir.empty() ? base.parent_path() : o.scratch_dir;
    if (cache_options.store.scratch_dir.empty()) cache_options.store.scratch_dir = ".";
    cache_options.store.compression = TileCompression::kZstd;
    Result<std::unique_ptr<TileCache>> cache_or = TileCache::Create(cache_options);
    if (!cache_or.ok()) return cache_or.status();
    const std::unique_ptr<TileCache> cache = std::move(cache_or).value();

    std::vector<std::unique_ptr<PyramidSink>> sinks = MakeSinks(base, o.out);
    std::vector<PyramidSink*> sink_ptrs;
    for (auto& s : sinks) sink_ptrs.push_back(s.get());
    PyramidInfo info = CanvasPyramidInfo(canvas.width, canvas.height);
    info.mm_per_pixel = alignment.posed ? canvas.gsd_m * 1000.0 : 0.0;
    PyramidBuilderOptions builder_options;
    builder_options.tile_size = ts;
    Result<std::unique_ptr<PyramidBuilder>> builder_or =
        PyramidBuilder::Create(cache.get(), info, sink_ptrs, builder_options);
    if (!builder_or.ok()) return builder_or.status();
    const std::unique_ptr<PyramidBuilder> builder = std::move(builder_or).value();

    const int64_t tiles_x = builder->tiles_x(0), tiles_y = builder->tiles_y(0);
    const int64_t total = tiles_x * tiles_y;
    report.tiles = total;
    Progress progress("render", total, "tiles");
    const int64_t tile_bytes = int64_t{ts} * ts * 4;
    // As in `soffit pyramid`: before each tile row wait until the writers are at most a third
    // of the tile cache behind, and never less than the backlog the plan made room for.
    const int64_t pending_rows =
        std::max({int64_t{2} * ts, backlog_rows,
                  report.plan.base.tile_cache / (tiles_x * tile_bytes) / 3 * ts});

    struct ThreadState {
      TileRenderer::Scratch scratch;
      std::vector<uint8_t> rgba;
    };
    // The journal: opened once the photometric model is settled, since tiles depend on it.
    std::unique_ptr<TileJournal> journal;
    if (!o.journal.empty()) {
      const uint64_t fp = Fingerprint()
                              .Add(o.journal_fingerprint)
                              .Add(static_cast<uint64_t>(ts))
                              .Add(static_cast<uint64_t>(canvas.width))
                              .Add(static_cast<uint64_t>(canvas.height))
                              .Add(report.photometric == "off" ? std::string("off")
                                                               : SavedPhotometricText(base))
                              .Add(static_cast<uint64_t>(report.bands))
                              .Add(report.interpolation)
                              .Add(static_cast<uint64_t>(o.mip_prefilter))
                              .Add(o.seams)
                              .Add(static_cast<uint64_t>(o.graph_cut.scale))
                              .value();
      Result<std::unique_ptr<TileJournal>> j = TileJournal::Open(o.journal, fp);
      if (!j.ok()) return j.status();
      journal = std::move(j).value();
    }
    tbb::enumerable_thread_specific<ThreadState> states;
    std::atomic<int64_t> rendered{0}, empty{0}, resumed{0}, image_cache_peak{0};
    RasterTileLoop(
        tiles_x, tiles_y, tokens,
        [&](int64_t) { return builder->WaitForSinks(pending_rows); },
        [&](int64_t tx, int64_t ty) {
          const int64_t i = ty * tiles_x + tx;
          const PixelRect tile{tx * ts, ty * ts, std::min<int64_t>(ts, canvas.width - tx * ts),
                               std::min<int64_t>(ts, canvas.height - ty * ts)};
          ThreadState& st = states.local();
          st.rgba.resize(static_cast<size_t>(tile.pixel_count() * 4));
          if (journal != nullptr && journal->Get(i, st.rgba.data(), st.rgba.size())) {
            resumed.fetch_add(1, std::memory_order_relaxed);
          } else {
            TileRenderStats stats;
            ThrowIfError(renderer.RenderRgba8(tile, &st.scratch, st.rgba.data(), 0, &stats));
            if (stats.layers > 0) {
              rendered.fetch_add(1, std::memory_order_relaxed);
              // Empty tiles cost nothing to redo; only rendered ones are journalled.
              if (journal != nullptr) {
                ThrowIfError(journal->Put(i, st.rgba.data(), st.rgba.size()));
              }
            } else {
              empty.fetch_add(1, std::memory_order_relaxed);
            }
          }
          UpdateMax(&image_cache_peak, reader.cache_bytes_used());
          ThrowIfError(builder->AddTile(tx, ty, st.rgba.data()));
          progress.Advance();
        });
    ThrowIfError(builder->Finish());
    progress.Finish();
    if (journal != nullptr) SOFFIT_RETURN_IF_ERROR(journal->Remove());
    report.tiles_resumed = resumed.load();
    report.tiles_rendered = rendered.load();
    report.tiles_empty = empty.load();
    report.image_cache_peak = image_cache_peak.load();
    report.tile_cache = cache->stats();
    for (const auto& s : sinks) report.outputs.push_back(s->name());
    report.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    report.peak_rss_bytes = PeakRssBytes();
    if (o.write_report) {
      std::filesystem::path rfile = base;
      rfile += ".render.json";
      SOFFIT_RETURN_IF_ERROR(WriteFileAtomically(rfile, report.ToJson()));
      report.outputs.push_back(rfile.string());
    }
    return report;
  } catch (const StatusError& e) {
    return e.status();
  }
}

}  // namespace soffit
