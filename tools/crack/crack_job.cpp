#include "tools/crack/crack_job.h"

#include <malloc.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "io/byte_size.h"
#include "io/codecs.h"
#include "io/dzi_writer.h"
#include "io/image_reader.h"
#include "io/progress.h"
#include "io/tiff_pyramid_writer.h"
#include "tiles/pyramid_builder.h"
#include "tools/crack/default_model.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

// A mosaic read through OpenImageIO's ImageCache: grey from RGB (Rec. 601 luma) or the first
// channel, validity from alpha (alpha 0 = no data) when there is one.
class ImageCrackSource final : public CrackCanvasSource {
 public:
  ImageCrackSource(const ImageReader& reader, fs::path path, const ImageInfo& info)
      : reader_(reader), path_(std::move(path)), info_(info) {
    colour_ = info.channels >= 3 && info.alpha_channel != 0 && info.alpha_channel != 1 &&
              info.alpha_channel != 2;
    alpha_ = info.alpha_channel;
    read_channels_ = std::max(colour_ ? 3 : 1, alpha_ + 1);
  }
  int64_t width() const override { return info_.width; }
  int64_t height() const override { return info_.height; }
  Status Read(int64_t x, int64_t y, int w, int h, uint8_t* grey, uint8_t* valid) const override {
    std::vector<uint8_t> buf(static_cast<size_t>(w) * h * read_channels_);
    SOFFIT_RETURN_IF_ERROR(
        reader_.Read(path_, x, y, w, h, 0, read_channels_, SampleType::kUint8, buf.data()));
    const size_t n = static_cast<size_t>(w) * h;
    for (size_t i = 0; i < n; ++i) {
      const uint8_t* p = &buf[i * read_channels_];
      grey[i] = colour_ ? static_cast<uint8_t>(
                              std::min(255.0, 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2] + 0.5))
                        : p[0];
      valid[i] = alpha_ >= 0 ? (p[alpha_] != 0) : 1;
    }
    return Status::Ok();
  }
  // The decoded mosaic tiles (the image cache's share of the budget) are of no use to the
  // passes after the blocks; freeing them, and handing the freed heap back to the system,
  // leaves that memory to the pyramids the maps pass builds.
  void ReadsDone() const override {
    reader_.ReleaseCache();
    malloc_trim(0);
  }

 private:
  const ImageReader& reader_;
  fs::path path_;
  ImageInfo info_;
  bool colour_ = false;
  int alpha_ = -1;
  int read_channels_ = 1;
};

// Presents a 1-channel mask pyramid to a writer as RGBA: a fixed colour with the mask as alpha.
// A grey mask tile would hide the mosaic under it in a viewer; as alpha it lies over it, and
// the builder's averaged reductions become soft alpha at coarse zoom rather than grey.
class MaskOverlaySink final : public PyramidSink {
 public:
  explicit MaskOverlaySink(std::unique_ptr<PyramidSink> inner) : inner_(std::move(inner)) {}

  Status Begin(const PyramidInfo& info, const LevelReader& reader) override {
    if (info.channels != 1 || info.sample != SampleType::kUint8) {
      return Status::Invalid(inner_->name() + ": the mask overlay needs a 1-channel 8-bit mask");
    }
    adapter_.mask = &reader;
    PyramidInfo rgba = info;
    rgba.channels = 4;
    return inner_->Begin(rgba, adapter_);
  }
  // Everything else is the inner writer's, forwarded (io/pyramid_sink.h's whole interface).
  bool wants_tiles() const override { return inner_->wants_tiles(); }
  Status RowsReady(int level, int64_t rows) override { return inner_->RowsReady(level, rows); }
  Status TileReady(int level, int64_t tx, int64_t ty) override {
    return inner_->TileReady(level, tx, ty);
  }
  Status Finish() override { return inner_->Finish(); }
  int64_t RowsConsumed(int level) const override { return inner_->RowsConsumed(level); }
  bool reports_consumption() const override { return inner_->reports_consumption(); }
  int64_t backlog() const override { return inner_->backlog(); }
  std::string name() const override { return inner_->name(); }

 private:
  struct Adapter final : LevelReader {
    const LevelReader* mask = nullptr;
    int tile_size() const override { return mask->tile_size(); }
    void Release(int level, int64_t tx, int64_t ty) const override {
      mask->Release(level, tx, ty);
    }
    Status Read(int level, int64_t x, int64_t y, int64_t w, int64_t h, void* out) const override {
      std::vector<uint8_t> m(static_cast<size_t>(w * h));
      SOFFIT_RETURN_IF_ERROR(mask->Read(level, x, y, w, h, m.data()));
      uint8_t* o = static_cast<uint8_t*>(out);
      for (size_t i = 0; i < m.size(); ++i) {
        o[4 * i + 0] = 255;  // a red that reads on grey concrete
        o[4 * i + 1] = 40;
        o[4 * i + 2] = 24;
        o[4 * i + 3] = m[i];
      }
      return Status::Ok();
    }
  };
  std::unique_ptr<PyramidSink> inner_;
  Adapter adapter_;
};

// mm per pixel from TIFF-style resolution tags, 0 when absent.
double ResolutionMmPerPixel(const fs::path& path) {
  Result<const CodecTable*> codecs = Codecs();
  if (!codecs.ok()) return 0;
  Result<ImageHeader> header = (*codecs)->read_header(path);
  if (!header.ok()) return 0;
  const float xres = header->x_resolution;
  const std::string& unit = header->resolution_unit;
  if (xres <= 0) return 0;
  if (unit == "cm") return 10.0 / xres;
  if (unit == "in" || unit == "inch") return 25.4 / xres;
  return 0;
}

}  // namespace

std::vector<std::string> CrackJobOutputs(const CrackJobOptions& options) {
  std::vector<std::string> out = {"cracks_mask.tif",       "crack_density.tif",
                                  "crack_heatmap.tif",     "crack_legend.svg",
                                  "crack_legend.png",      "cracks_canvas.geojson",
                                  "cracks_surface.geojson", "crack_stats.json",
                                  "crack_stats.csv"};
  if (options.dzi) {
    out.push_back("cracks_mask.dzi");
    out.push_back("crack_heatmap.dzi");
  }
  return out;
}

Result<CrackJobReport> RunCrackJob(const fs::path& input, const fs::path& out_dir,
                                   const CrackJobOptions& a) {
  const int threads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const int64_t budget = a.memory_budget;

  CrackJobReport report;
  if (a.model.empty()) {
    Result<fs::path> found = DefaultCrackModelPath();
    if (!found.ok()) return found.status();
    report.model = *found;
  } else {
    report.model = a.model;
  }
  Result<std::unique_ptr<CrackClassifier>> loaded = CrackClassifier::Load(report.model);
  if (!loaded.ok()) return loaded.status();
  std::unique_ptr<CrackClassifier> model = std::move(loaded).value();
  report.classifier = ClassifierName(model->kind());

  CrackMapOptions o;
  o.detect.features.block_size = model->info().block_size;
  o.detect.features.percentile = model->info().percentile;
  o.detect.threshold = a.threshold;
  o.detect.low_threshold = a.low_threshold;
  if (a.closing >= 0) o.detect.mask.closing_radius_px = a.closing;
  if (a.min_extent >= 0) o.detect.mask.min_component_px = a.min_extent;
  o.density_window_mm = a.window_mm;
  o.density_max = a.density_max;
  o.segment_m = a.segment_m;
  o.tile_size = a.tile_size;
  o.tokens = std::max(2, threads);
  o.frame.origin_u_m = a.origin_u_m;
  o.frame.origin_v_m = a.origin_v_m;

  // Memory: per-token scratch first (the largest work tile that fits a third of the budget),
  // then the usual split of the rest between the image cache and the tile cache.
  for (int wt : {32, 24, 16, 8}) {
    o.work_tile_blocks = wt;
    if (o.tokens * ScratchBytesPerToken(o) <= (budget - kFixedOverheadBytes) / 3) break;
  }
  report.scratch_bytes = o.tokens * ScratchBytesPerToken(o);
  const int64_t tile_bytes = int64_t{o.tile_size} * o.tile_size * 4;
  const int64_t need =
      MinimumBudget(3 * PyramidBuilder::MinimumBudgetBytes(
                            PyramidInfo{1, 1, 4, SampleType::kUint8, 0}, o.tile_size, threads) +
                        (16 << 20),
                    tile_bytes, threads) +
      report.scratch_bytes;
  if (budget < need) {
    return Status::Invalid("--memory: " + FormatBytes(static_cast<double>(budget)) +
                           " is too small for the crack stage on " + std::to_string(threads) +
                           " threads; give at least " + FormatBytes(static_cast<double>(need)));
  }
  // The caches' share, less what the process already holds (never below the least the stage
  // needs). The tiling above stays a function of the budget alone, so the outputs are the same
  // in a fresh process and in the mosaic's.
  const int64_t carried = std::clamp<int64_t>(a.carried_bytes, 0, budget - need);
  report.plan = PlanMemory(budget - report.scratch_bytes - carried, tile_bytes, threads);

  ImageReader reader(ImageReaderOptions{report.plan.image_cache, 256});
  Result<ImageInfo> input_info = reader.Info(input);
  if (!input_info.ok()) return input_info.status();
  const ImageInfo info = *input_info;
  o.frame.mm_per_pixel = a.mm_per_pixel > 0 ? a.mm_per_pixel : ResolutionMmPerPixel(input);
  if (!(o.frame.mm_per_pixel > 0)) {
    return Status::Invalid(input.string() +
                           ": no resolution tags; give the ground sample distance with "
                           "--mm-per-pixel");
  }
  SOFFIT_RETURN_IF_ERROR(o.Check());
  const ImageCrackSource source(reader, input, info);

  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status::IoError(out_dir.string() + ": cannot create folder: " + ec.message());

  TileCacheOptions cache_options;
  cache_options.budget_bytes = report.plan.tile_cache;
  cache_options.store.scratch_dir = a.scratch.empty() ? out_dir : a.scratch;
  cache_options.store.compression = TileCompression::kZstd;
  Result<std::unique_ptr<TileCache>> created = TileCache::Create(cache_options);
  if (!created.ok()) return created.status();
  std::unique_ptr<TileCache> cache = std::move(created).value();

  // Writers: the mask lossless (deflate TIFF; PNG Deep Zoom overlay), the density as float
  // TIFF, the heatmap as JPEG TIFF and PNG Deep Zoom (PNG keeps its transparency).
  TiffPyramidOptions mask_tiff;
  mask_tiff.compression = TiffCompression::kDeflate;
  TiffPyramidOptions density_tiff;
  density_tiff.compression = TiffCompression::kDeflate;
  TiffPyramidOptions heat_tiff;
  heat_tiff.compression = TiffCompression::kJpeg;
  heat_tiff.jpeg_quality = a.quality;
  DziOptions png_dzi;
  png_dzi.format = DziOptions::Format::kPng;
  std::vector<std::unique_ptr<PyramidSink>> sinks;
  CrackMapOutputs outputs;
  auto add = [&](std::vector<PyramidSink*>* to, std::unique_ptr<PyramidSink> s) {
    to->push_back(s.get());
    sinks.push_back(std::move(s));
  };
  add(&outputs.mask, std::make_unique<TiffPyramidWriter>(out_dir / "cracks_mask.tif", mask_tiff));
  add(&outputs.density,
      std::make_unique<TiffPyramidWriter>(out_dir / "crack_density.tif", density_tiff));
  add(&outputs.heatmap,
      std::make_unique<TiffPyramidWriter>(out_dir / "crack_heatmap.tif", heat_tiff));
  if (a.dzi) {
    add(&outputs.mask, std::make_unique<MaskOverlaySink>(
                           std::make_unique<DziWriter>(out_dir / "cracks_mask.dzi", png_dzi)));
    add(&outputs.heatmap,
        std::make_unique<DziWriter>(out_dir / "crack_heatmap.dzi", png_dzi));
  }

  Result<CrackMapSummary> mapped = MapCracks(source, *model, o, cache.get(), outputs);
  if (!mapped.ok()) return mapped.status();
  report.summary = std::move(mapped).value();
  const CrackMapSummary& s = report.summary;
  report.cache = cache->stats();
  report.mm_per_pixel = o.frame.mm_per_pixel;
  report.window_mm = o.density_window_mm;
  report.density_max = o.density_max;

  const SurfaceFrame& frame = o.frame;
  SOFFIT_RETURN_IF_ERROR(WriteCrackGeoJson(out_dir / "cracks_canvas.geojson", s.polylines, frame,
                                           GeoJsonCoordinates::kCanvasPixels));
  SOFFIT_RETURN_IF_ERROR(WriteCrackGeoJson(out_dir / "cracks_surface.geojson", s.polylines, frame,
                                           GeoJsonCoordinates::kSurfaceMetres));
  SOFFIT_RETURN_IF_ERROR(
      WriteDensityLegend(out_dir / "crack_legend.svg", out_dir / "crack_legend.png", o.density()));
  const nlohmann::json extra = {{"input", input.string()},
                                {"model", report.model.string()},
                                {"classifier", report.classifier},
                                {"mm_per_pixel", frame.mm_per_pixel},
                                {"origin_m", {frame.origin_u_m, frame.origin_v_m}},
                                {"block_size_px", o.detect.features.block_size},
                                {"density_window_mm", o.density_window_mm},
                                {"density_max", o.density_max},
                                {"canvas", {{"width", s.width}, {"height", s.height}}},
                                {"blocks", {{"valid", s.valid_blocks}, {"crack", s.crack_blocks}}},
                                {"polylines", s.polylines.polylines.size()}};
  report.stats = RegionStatsJson(s.regions, extra);
  report.stats["cracks"] = s.polylines.crack_count;
  SOFFIT_RETURN_IF_ERROR(WriteRegionStatsJson(out_dir / "crack_stats.json", s.regions, extra));
  SOFFIT_RETURN_IF_ERROR(WriteRegionStatsCsv(out_dir / "crack_stats.csv", s.regions));
  return report;
}

void PrintCrackJobSummary(const CrackJobReport& r, std::FILE* out) {
  const CrackMapSummary& s = r.summary;
  const double seconds = s.seconds_blocks + s.seconds_tables + s.seconds_maps;
  std::fprintf(out,
               "cracks   %lld x %lld px at %.3g mm/px: %lld of %lld blocks crack (%.2f%%), "
               "%lld cracks, %zu polylines, %.2f m of crack\n",
               static_cast<long long>(s.width), static_cast<long long>(s.height), r.mm_per_pixel,
               static_cast<long long>(s.crack_blocks), static_cast<long long>(s.valid_blocks),
               s.valid_blocks ? 100.0 * s.crack_blocks / s.valid_blocks : 0.0,
               static_cast<long long>(s.polylines.crack_count), s.polylines.polylines.size(),
               s.regions.total.crack_length_m);
  std::fprintf(out, "time     %s (blocks %s, tables %s, maps %s), %.1f megapixels/s\n",
               FormatDuration(seconds).c_str(), FormatDuration(s.seconds_blocks).c_str(),
               FormatDuration(s.seconds_tables).c_str(), FormatDuration(s.seconds_maps).c_str(),
               s.width * s.height / 1e6 / std::max(seconds, 1e-9));
  std::fprintf(out, "memory   tile cache peak %s of %s, spilled %s, image cache %s, scratch %s\n",
               FormatBytes(static_cast<double>(r.cache.peak_bytes)).c_str(),
               FormatBytes(static_cast<double>(r.plan.tile_cache)).c_str(),
               FormatBytes(static_cast<double>(r.cache.bytes_spilled)).c_str(),
               FormatBytes(static_cast<double>(r.plan.image_cache)).c_str(),
               FormatBytes(static_cast<double>(r.scratch_bytes)).c_str());
}

}  // namespace soffit
