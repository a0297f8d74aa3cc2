#include "tools/output_options.h"

#include <sstream>

#include "io/dzi_writer.h"
#include "io/status.h"
#include "io/tiff_pyramid_writer.h"

namespace soffit {
namespace {

std::vector<std::string> SplitFormats(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

bool HasFormat(const std::string& list, const std::string& name) {
  for (const auto& f : SplitFormats(list)) {
    if (f == name) return true;
  }
  return false;
}

}  // namespace

bool OutputOptions::tiff() const { return HasFormat(formats, "tiff"); }
bool OutputOptions::dzi() const { return HasFormat(formats, "dzi"); }

void AddOutputOptions(CLI::App* cmd, OutputOptions* o) {
  cmd->add_option("--format", o->formats, "Outputs to write, comma-separated: tiff, dzi")
      ->capture_default_str();
  cmd->add_option("--tile-size", o->tile_size, "TIFF tile size (a multiple of 16; 256 or 512)")
      ->capture_default_str();
  cmd->add_option("--compression", o->compression, "TIFF compression: jpeg, deflate, zstd, none")
      ->check(CLI::IsMember({"jpeg", "deflate", "zstd", "none"}))
      ->capture_default_str();
  cmd->add_option("--quality", o->quality, "JPEG quality (TIFF and DZI), 1-100")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--tiff-layout", o->tiff_layout,
                  "TIFF pyramid layout: chain (GDAL, OpenSlide) or subifd (OME, QuPath)")
      ->check(CLI::IsMember({"chain", "subifd"}))
      ->capture_default_str();
  cmd->add_option("--bigtiff", o->bigtiff, "BigTIFF: auto (when it could pass 4 GiB), yes, no")
      ->check(CLI::IsMember({"auto", "yes", "no"}))
      ->capture_default_str();
  cmd->add_option("--dzi-tile-size", o->dzi_tile_size, "Deep Zoom tile size")
      ->capture_default_str();
  cmd->add_option("--dzi-overlap", o->dzi_overlap, "Deep Zoom tile overlap")
      ->capture_default_str();
  cmd->add_option("--dzi-format", o->dzi_format, "Deep Zoom tile format: jpeg or png")
      ->check(CLI::IsMember({"jpeg", "png"}))
      ->capture_default_str();
}

void CheckOutputOptions(const OutputOptions& o) {
  const auto formats = SplitFormats(o.formats);
  if (formats.empty()) throw StatusError(Status::Invalid("--format: name at least one of tiff, dzi"));
  for (const auto& f : formats) {
    if (f != "tiff" && f != "dzi") {
      throw StatusError(Status::Invalid("--format: unknown output \"" + f + "\" (tiff, dzi)"));
    }
  }
}

std::filesystem::path OutputBase(const std::filesystem::path& o) {
  const std::string ext = o.extension().string();
  if (ext == ".tif" || ext == ".tiff" || ext == ".dzi") {
    return o.parent_path() / o.stem();
  }
  return o;
}

std::vector<std::unique_ptr<PyramidSink>> MakeSinks(const std::filesystem::path& base,
                                                    const OutputOptions& o,
                                                    int64_t dzi_staged_bytes) {
  CheckOutputOptions(o);
  std::vector<std::unique_ptr<PyramidSink>> sinks;
  if (o.tiff()) {
    TiffPyramidOptions t;
    t.tile_size = o.tile_size;
    t.jpeg_quality = o.quality;
    t.compression = o.compression == "jpeg"      ? TiffCompression::kJpeg
                    : o.compression == "deflate" ? TiffCompression::kDeflate
                    : o.compression == "zstd"    ? TiffCompression::kZstd
                                                 : TiffCompression::kNone;
    t.layout = o.tiff_layout == "subifd" ? TiffPyramidOptions::Layout::kSubIfd
                                         : TiffPyramidOptions::Layout::kChain;
    t.bigtiff = o.bigtiff == "yes"  ? TiffPyramidOptions::BigTiff::kAlways
                : o.bigtiff == "no" ? TiffPyramidOptions::BigTiff::kNever
                                    : TiffPyramidOptions::BigTiff::kAuto;
    t.flat = o.tiff_flat;
    t.level0_stripe = o.tiff_level0_stripe;
    const Status s = t.Check();
    if (!s.ok()) throw StatusError(Status::Invalid(s.message()));
    std::filesystem::path path = base;
    path += ".tif";
    sinks.push_back(std::make_unique<TiffPyramidWriter>(path, t));
  }
  if (o.dzi()) {
    DziOptions d;
    d.tile_size = o.dzi_tile_size;
    d.overlap = o.dzi_overlap;
    d.jpeg_quality = o.quality;
    d.format = o.dzi_format == "png" ? DziOptions::Format::kPng : DziOptions::Format::kJpeg;
    d.max_staged_bytes = dzi_staged_bytes;
    const Status s = d.Check();
    if (!s.ok()) throw StatusError(Status::Invalid(s.message()));
    std::filesystem::path path = base;
    path += ".dzi";
    sinks.push_back(std::make_unique<DziWriter>(path, d));
  }
  return sinks;
}

}  // namespace soffit
