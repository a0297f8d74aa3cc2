// soffit cracks MOSAIC -o OUT: STRUM crack detection and crack density on any mosaic (ours or
// anyone's, pyramidal or flat TIFF, or any image OpenImageIO reads), tile by tile in bounded
// memory (docs/cracks.md). Writes into the folder OUT:
//   cracks_mask.tif/.dzi      the crack mask (255 = crack), lossless
//   crack_density.tif         the density layer (float: share of the window in crack blocks)
//   crack_heatmap.tif/.dzi    the density as colour (viridis), no-data transparent
//   crack_legend.svg/.png     the heatmap's legend and colour bar
//   cracks_canvas.geojson     crack polylines in canvas pixels
//   cracks_surface.geojson    the same in surface metres
//   crack_stats.json/.csv     per span segment: area, crack blocks, cracks per m2, length...
#include <OpenImageIO/imageio.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "engine/crack/crack_mapper.h"
#include "io/byte_size.h"
#include "io/dzi_writer.h"
#include "io/image_reader.h"
#include "io/progress.h"
#include "io/tiff_pyramid_writer.h"
#include "tiles/pyramid_builder.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/crack/default_model.h"
#include "tools/memory_plan.h"
#include "tools/output_options.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

struct CracksArgs {
  std::string input;
  std::string output;
  std::string model;
  std::string memory = "1GiB";
  int threads = 0;
  std::string scratch;
  double mm_per_pixel = 0;
  double origin_u = 0, origin_v = 0;
  double threshold = -1;
  double low_threshold = -1;
  int closing = -1;
  int min_extent = -1;
  double window_mm = 300;
  double density_max = 0.10;
  double segment_m = 1.0;
  int tile_size = 256;
  bool no_dzi = false;
  int quality = 85;
};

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

 private:
  const ImageReader& reader_;
  fs::path path_;
  ImageInfo info_;
  bool colour_ = false;
  int alpha_ = -1;
  int read_channels_ = 1;
};

// mm per pixel from TIFF-style resolution tags, 0 when absent.
double ResolutionMmPerPixel(const fs::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) return 0;
  const OIIO::ImageSpec& spec = in->spec();
  const float xres = spec.get_float_attribute("XResolution", 0.f);
  const std::string unit = spec.get_string_attribute("ResolutionUnit", "");
  in->close();
  if (xres <= 0) return 0;
  if (unit == "cm") return 10.0 / xres;
  if (unit == "in" || unit == "inch") return 25.4 / xres;
  return 0;
}

void RunCracks(const CracksArgs& a) {
  const int64_t budget = ValueOrThrow(ParseByteSize(a.memory, "--memory"));
  const int threads = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);

  const fs::path model_path =
      a.model.empty() ? ValueOrThrow(DefaultCrackModelPath()) : fs::path(a.model);
  std::unique_ptr<CrackClassifier> model = ValueOrThrow(CrackClassifier::Load(model_path));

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
  o.frame.origin_u_m = a.origin_u;
  o.frame.origin_v_m = a.origin_v;

  // Memory: per-token scratch first (the largest work tile that fits a third of the budget),
  // then the usual split of the rest between the image cache and the tile cache.
  for (int wt : {32, 24, 16, 8}) {
    o.work_tile_blocks = wt;
    if (o.tokens * ScratchBytesPerToken(o) <= (budget - kFixedOverheadBytes) / 3) break;
  }
  const int64_t scratch = o.tokens * ScratchBytesPerToken(o);
  const int64_t tile_bytes = int64_t{o.tile_size} * o.tile_size * 4;
  const MemoryPlan plan = PlanMemory(budget - scratch, tile_bytes, threads);
  const int64_t need =
      MinimumBudget(3 * PyramidBuilder::MinimumBudgetBytes(
                            PyramidInfo{1, 1, 4, SampleType::kUint8, 0}, o.tile_size, threads) +
                        (16 << 20),
                    tile_bytes, threads) +
      scratch;
  if (budget < need) {
    throw StatusError(Status::Invalid("--memory: " + a.memory + " is too small for " +
                                      std::to_string(threads) + " threads; give at least " +
                                      FormatBytes(static_cast<double>(need))));
  }

  ImageReader reader(ImageReaderOptions{plan.image_cache, 256});
  const ImageInfo info = ValueOrThrow(reader.Info(a.input));
  o.frame.mm_per_pixel = a.mm_per_pixel > 0 ? a.mm_per_pixel : ResolutionMmPerPixel(a.input);
  if (!(o.frame.mm_per_pixel > 0)) {
    throw StatusError(Status::Invalid(
        a.input + ": no resolution tags; give the ground sample distance with --mm-per-pixel"));
  }
  ThrowIfError(o.Check());
  const ImageCrackSource source(reader, a.input, info);

  std::error_code ec;
  fs::create_directories(a.output, ec);
  if (ec) throw StatusError(Status::IoError(a.output + ": cannot create folder: " + ec.message()));
  const fs::path out(a.output);

  TileCacheOptions cache_options;
  cache_options.budget_bytes = plan.tile_cache;
  cache_options.store.scratch_dir = a.scratch.empty() ? out : fs::path(a.scratch);
  cache_options.store.compression = TileCompression::kZstd;
  std::unique_ptr<TileCache> cache = ValueOrThrow(TileCache::Create(cache_options));

  // Writers: the mask lossless (deflate TIFF, PNG Deep Zoom), the density as float TIFF, the
  // heatmap as JPEG TIFF and Deep Zoom (PNG tiles keep its transparency).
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
  add(&outputs.mask, std::make_unique<TiffPyramidWriter>(out / "cracks_mask.tif", mask_tiff));
  add(&outputs.density,
      std::make_unique<TiffPyramidWriter>(out / "crack_density.tif", density_tiff));
  add(&outputs.heatmap, std::make_unique<TiffPyramidWriter>(out / "crack_heatmap.tif", heat_tiff));
  if (!a.no_dzi) {
    add(&outputs.mask, std::make_unique<DziWriter>(out / "cracks_mask.dzi", png_dzi));
    add(&outputs.heatmap, std::make_unique<DziWriter>(out / "crack_heatmap.dzi", png_dzi));
  }

  const CrackMapSummary s = ValueOrThrow(MapCracks(source, *model, o, cache.get(), outputs));

  const SurfaceFrame& frame = o.frame;
  ThrowIfError(WriteCrackGeoJson(out / "cracks_canvas.geojson", s.polylines, frame,
                                 GeoJsonCoordinates::kCanvasPixels));
  ThrowIfError(WriteCrackGeoJson(out / "cracks_surface.geojson", s.polylines, frame,
                                 GeoJsonCoordinates::kSurfaceMetres));
  ThrowIfError(WriteDensityLegend(out / "crack_legend.svg", out / "crack_legend.png", o.density()));
  nlohmann::json extra = {{"input", a.input},
                          {"model", model_path.string()},
                          {"classifier", ClassifierName(model->kind())},
                          {"mm_per_pixel", frame.mm_per_pixel},
                          {"origin_m", {frame.origin_u_m, frame.origin_v_m}},
                          {"block_size_px", o.detect.features.block_size},
                          {"density_window_mm", o.density_window_mm},
                          {"canvas", {{"width", s.width}, {"height", s.height}}},
                          {"blocks", {{"valid", s.valid_blocks}, {"crack", s.crack_blocks}}},
                          {"polylines", s.polylines.polylines.size()}};
  ThrowIfError(WriteRegionStatsJson(out / "crack_stats.json", s.regions, extra));
  ThrowIfError(WriteRegionStatsCsv(out / "crack_stats.csv", s.regions));

  const double seconds = s.seconds_blocks + s.seconds_tables + s.seconds_maps;
  std::printf(
      "cracks   %lld x %lld px at %.3g mm/px: %lld of %lld blocks crack (%.2f%%), "
      "%lld cracks, %zu polylines, %.2f m of crack\n",
      static_cast<long long>(s.width), static_cast<long long>(s.height), frame.mm_per_pixel,
      static_cast<long long>(s.crack_blocks), static_cast<long long>(s.valid_blocks),
      s.valid_blocks ? 100.0 * s.crack_blocks / s.valid_blocks : 0.0,
      static_cast<long long>(s.polylines.crack_count), s.polylines.polylines.size(),
      s.regions.total.crack_length_m);
  std::printf("time     %s (blocks %s, tables %s, maps %s), %.1f megapixels/s\n",
              FormatDuration(seconds).c_str(), FormatDuration(s.seconds_blocks).c_str(),
              FormatDuration(s.seconds_tables).c_str(), FormatDuration(s.seconds_maps).c_str(),
              s.width * s.height / 1e6 / std::max(seconds, 1e-9));
  const TileCacheStats st = cache->stats();
  std::printf("memory   tile cache peak %s of %s, spilled %s, image cache %s, scratch %s\n",
              FormatBytes(static_cast<double>(st.peak_bytes)).c_str(),
              FormatBytes(static_cast<double>(plan.tile_cache)).c_str(),
              FormatBytes(static_cast<double>(st.bytes_spilled)).c_str(),
              FormatBytes(static_cast<double>(plan.image_cache)).c_str(),
              FormatBytes(static_cast<double>(scratch)).c_str());
  std::printf(
      "wrote    %s/: cracks_mask, crack_density, crack_heatmap (.tif%s), legend, "
      "cracks_canvas.geojson, cracks_surface.geojson, crack_stats.json/.csv\n",
      a.output.c_str(), a.no_dzi ? "" : ", .dzi");
}

}  // namespace

void AddCracksCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "cracks",
      "Find the cracks in a mosaic and map their density (STRUM classifier), in bounded memory");
  auto a = std::make_shared<CracksArgs>();
  cmd->add_option("MOSAIC", a->input, "Mosaic: pyramidal or flat TIFF, or any image OIIO reads")
      ->required();
  cmd->add_option("-o,--output", a->output, "Output folder")->required();
  cmd->add_option("--model", a->model, "Crack model (default: the shipped synthetic-trained one)");
  cmd->add_option("--memory", a->memory, "Memory budget for the whole run")->capture_default_str();
  cmd->add_option("--threads", a->threads, "Worker threads (0: all cores)");
  cmd->add_option("--scratch", a->scratch, "Folder for spilled tiles (default: the output)");
  cmd->add_option("--mm-per-pixel", a->mm_per_pixel,
                  "Ground sample distance (default: the TIFF's resolution tags)");
  cmd->add_option("--origin-u", a->origin_u, "Surface u of canvas pixel (0, 0), metres");
  cmd->add_option("--origin-v", a->origin_v, "Surface v of canvas pixel (0, 0), metres");
  cmd->add_option("--threshold", a->threshold, "Crack score threshold (default: the model's)");
  cmd->add_option("--low-threshold", a->low_threshold,
                  "Hysteresis: blocks this sure next to crack blocks are cracks too (default: "
                  "the model's)");
  cmd->add_option("--closing", a->closing, "Closing radius of the mask clean-up, px (default 2)");
  cmd->add_option("--min-extent", a->min_extent,
                  "Drop mask components shorter than this, px (default 24)");
  cmd->add_option("--window-mm", a->window_mm, "Crack density window side, mm")
      ->capture_default_str();
  cmd->add_option("--density-max", a->density_max, "Density at the top of the heatmap's scale")
      ->capture_default_str();
  cmd->add_option("--segment-m", a->segment_m, "Span segment length of the statistics, metres")
      ->capture_default_str();
  cmd->add_option("--tile-size", a->tile_size, "Output tile size, px")->capture_default_str();
  cmd->add_option("--quality", a->quality, "JPEG quality of the heatmap TIFF")
      ->capture_default_str();
  cmd->add_flag("--no-dzi", a->no_dzi, "Write no Deep Zoom layers");
  cmd->callback([a, exit_code] {
    RunCracks(*a);
    *exit_code = 0;
  });
}

}  // namespace soffit
