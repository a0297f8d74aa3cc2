#include "io/layer_placement.h"

#include <tiffio.h>

#include <cmath>
#include <memory>
#include <string>
#include <system_error>

#include "io/tiff_open.h"

namespace soffit {
namespace {

struct TiffCloser {
  void operator()(TIFF* t) const { TIFFClose(t); }
};

// Offset in pixels from a position tag and its resolution; `axis` is "X" or "Y".
Result<int64_t> PixelOffset(TIFF* tif, const std::string& name, const char* axis,
                            uint32_t position_tag, uint32_t resolution_tag) {
  float position = 0;
  if (TIFFGetField(tif, position_tag, &position) != 1) {
    return Status::Invalid(name + ": " + axis +
                           "POSITION: missing (a layer must carry its canvas position, as "
                           "nona writes it)");
  }
  float resolution = 0;
  if (TIFFGetField(tif, resolution_tag, &resolution) != 1 || !(resolution > 0)) {
    return Status::Invalid(name + ": " + axis + "RESOLUTION: missing or zero (needed to turn " +
                           axis + "POSITION into pixels)");
  }
  const double px = static_cast<double>(position) * resolution;
  if (!std::isfinite(px) || px < 0 || px > 1e12) {
    return Status::Invalid(name + ": " + axis + "POSITION: " + std::to_string(px) +
                           " pixels is not a canvas offset");
  }
  // A float quotient times the resolution comes back within a small fraction of a pixel; more
  // than a quarter means the writer placed the layer between pixels, which we cannot honour.
  const double rounded = std::nearbyint(px);
  if (std::fabs(px - rounded) > 0.25) {
    return Status::Invalid(name + ": " + axis + "POSITION: " + std::to_string(px) +
                           " pixels is not a whole pixel offset");
  }
  return static_cast<int64_t>(rounded);
}

}  // namespace

Result<LayerPlacement> ReadLayerPlacement(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return Status::NotFound(name + ": no such file");
  std::string tiff_error;
  std::unique_ptr<TIFF, TiffCloser> tif(OpenTiffQuietly(file, "r", &tiff_error));
  if (!tif) {
    return Status::Invalid(name + ": not a readable TIFF" +
                           (tiff_error.empty() ? std::string() : " (" + tiff_error + ")"));
  }
  LayerPlacement p;
  uint32_t w = 0, h = 0;
  uint16_t spp = 1, bps = 8;
  TIFFGetField(tif.get(), TIFFTAG_IMAGEWIDTH, &w);
  TIFFGetField(tif.get(), TIFFTAG_IMAGELENGTH, &h);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_BITSPERSAMPLE, &bps);
  p.width = w;
  p.height = h;
  p.channels = spp;
  p.bits_per_sample = bps;
  if (w == 0 || h == 0) return Status::Invalid(name + ": IMAGEWIDTH: empty image");
  if (bps != 8 && bps != 16) {
    return Status::Invalid(name + ": BITSPERSAMPLE: " + std::to_string(bps) +
                           " bits per sample (layers must be 8 or 16-bit)");
  }
  uint16_t extra_count = 0;
  uint16_t* extra_types = nullptr;
  if (TIFFGetField(tif.get(), TIFFTAG_EXTRASAMPLES, &extra_count, &extra_types) == 1 &&
      extra_count > 0) {
    // The first extra sample after the colour is alpha when it says so; an unspecified extra
    // sample on grey+1 or RGB+1 is taken as alpha too, as Enblend and OpenImageIO do.
    const int colour = spp - extra_count;
    const uint16_t t = extra_types[0];
    if ((colour == 1 || colour == 3) &&
        (t == EXTRASAMPLE_ASSOCALPHA || t == EXTRASAMPLE_UNASSALPHA ||
         (t == EXTRASAMPLE_UNSPECIFIED && extra_count == 1))) {
      p.alpha_channel = colour;
    }
  }
  if (p.alpha_channel < 0) {
    return Status::Invalid(name + ": EXTRASAMPLES: no alpha channel (" + std::to_string(spp) +
                           " channel(s); layers need RGBA, the alpha marking where they have "
                           "data)");
  }
  Result<int64_t> x = PixelOffset(tif.get(), name, "X", TIFFTAG_XPOSITION, TIFFTAG_XRESOLUTION);
  if (!x.ok()) return x.status();
  Result<int64_t> y = PixelOffset(tif.get(), name, "Y", TIFFTAG_YPOSITION, TIFFTAG_YRESOLUTION);
  if (!y.ok()) return y.status();
  p.x = *x;
  p.y = *y;
  uint32_t full = 0;
  if (TIFFGetField(tif.get(), TIFFTAG_PIXAR_IMAGEFULLWIDTH, &full) == 1) p.full_width = full;
  full = 0;
  if (TIFFGetField(tif.get(), TIFFTAG_PIXAR_IMAGEFULLLENGTH, &full) == 1) p.full_height = full;
  return p;
}

}  // namespace soffit
