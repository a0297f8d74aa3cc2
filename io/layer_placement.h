// LayerPlacement: where a pre-warped layer (a TIFF as Hugin's nona writes it) sits on the
// common canvas, read from its TIFF tags with libtiff.
//
// nona writes each remapped image cropped to its footprint with
//   XPOSITION / YPOSITION  the offset in resolution units (pixels / XRESOLUTION),
//   XRESOLUTION / YRESOLUTION  pixels per unit (150 per inch by default),
//   PIXAR_IMAGEFULLWIDTH / PIXAR_IMAGEFULLLENGTH  the whole canvas (optional),
//   ExtraSamples  one alpha channel after the colour (associated or not; a binary mask).
// The pixel offset is position x resolution rounded to the nearest pixel (nona stores the
// quotient as a 32-bit float, so it comes back a few thousandths off).
//
// Errors are values naming the file and the tag: "a.tif: XPOSITION: missing (...)".
// Thread safety: a free function with no shared state (libtiff handles are per call).
#pragma once

#include <cstdint>
#include <filesystem>

#include "io/status.h"

namespace soffit {

struct LayerPlacement {
  int64_t x = 0;  // canvas offset of the layer's top-left pixel
  int64_t y = 0;
  int64_t width = 0;
  int64_t height = 0;
  int channels = 0;
  int alpha_channel = -1;   // index of the alpha sample (-1: none)
  int bits_per_sample = 8;  // 8 or 16 (other depths are refused)
  int64_t full_width = 0;   // PIXAR_IMAGEFULLWIDTH, 0 when absent
  int64_t full_height = 0;
};

// Reads the placement tags of the first directory of a TIFF. Fails with kInvalidInput when the
// file is not a TIFF, has no alpha channel, lacks XPOSITION/YPOSITION or their resolution, or
// has a sample depth other than 8 or 16 bits; kNotFound when it does not exist.
Result<LayerPlacement> ReadLayerPlacement(const std::filesystem::path& file);

}  // namespace soffit
