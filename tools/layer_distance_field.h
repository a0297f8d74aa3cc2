// DistanceField: how far each pixel of a layer lies inside its alpha border, for the
// nearest-feature seams of `soffit blend` (tools/blend_command.cpp).
//
// Computed once per layer, before any tile, on a grid of cells of `scale` x `scale` layer
// pixels (a power of two) with a one-cell border of "outside" around the layer: cells at least
// half covered (alpha >= 50%) are inside, and an exact Euclidean distance transform
// (Felzenszwalb & Huttenlocher) gives each cell centre's distance to the nearest outside cell
// centre, less half a cell, in layer pixels. Read back by bilinear interpolation between cell
// centres, so a pixel's distance is a pointwise function of its position: every tile sees the
// same seams.
//
// Memory: 4 bytes per cell, plus one band of 256 alpha rows while computing.
// Thread safety: ComputeDistanceField may run for different layers at once (the reader is
// thread safe); a DistanceField is immutable once made.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "io/image_reader.h"
#include "io/layer_placement.h"
#include "io/status.h"

namespace soffit {

struct DistanceField {
  int scale = 8;
  int cells_x = 0;  // border included
  int cells_y = 0;
  std::vector<float> d;
  float at(int cx, int cy) const { return d[static_cast<size_t>(cy) * cells_x + cx]; }
};

// Reads `file`'s alpha (channel place.alpha_channel) band by band and builds its field.
Result<DistanceField> ComputeDistanceField(const ImageReader& reader,
                                           const std::filesystem::path& file,
                                           const LayerPlacement& place, int scale);

// The same field from validity rows a caller reads itself (one that reads the layer's pixels
// anyway, as the coarse stage of `soffit blend` does): AddRow once per row, in any order,
// then Finish. Memory: 4 bytes per cell. One thread per builder.
class DistanceFieldBuilder {
 public:
  DistanceFieldBuilder(int64_t width, int64_t height, int scale);
  // Row `y` of the layer: `width` flags, 1 where alpha is at least 50%, else 0.
  void AddRow(int64_t y, const uint8_t* valid);
  DistanceField Finish();

 private:
  int64_t width_;
  int shift_;
  DistanceField df_;
  std::vector<float> covered_;  // valid pixels per cell
};

}  // namespace soffit
