// SeamLabels: a seam owner per cell of a reduced canvas, stored as a tiled label layer, and
// the rule that turns it into full-resolution owners (the graph-cut seams of
// engine/render/graph_cut_seams.h).
//
// Cell (cx, cy) covers canvas pixels [s cx, s cx + s) x [s cy, s cy + s) for the scale s (a
// power of two) and stands for the canvas point at its centre, (s cx + (s - 1) / 2, ...).
// Its label is an image index, or -1 where no image is valid. Labels are kept in tiles of
// kTile x kTile cells, a tile allocated on its first Set, so the canvas's empty parts cost
// nothing: 4 bytes per labelled cell, 4 / s^2 bytes per canvas pixel (1 MiB per 16
// megapixels at s = 8).
//
// Full-resolution owners (Apply): a pixel where two or more images are valid goes to the valid
// image with the largest bilinear share of the four cells around it (each cell's weight goes to
// its label; ties to the earlier layer, i.e. the lower image index). A pixel where no valid
// image has a share (the label layer names only images that are invalid there, as along a
// footprint's edge) keeps the owner it came in with, the nearest-feature one
// (engine/render/seam_owner.h). Pixels with one valid image keep it. The rule reads only the
// pixel's position, the labels and which images are valid there, so tiles agree without
// talking, and the owners stay a partition of the covered pixels. The bilinear shares make the
// seam follow the label boundary smoothly rather than as a staircase of s-pixel steps.
//
// Thread safety: Set is not thread safe; once built, the const methods may be called from any
// number of threads. Memory: the allocated tiles (bytes()).
#pragma once

#include <cstdint>
#include <vector>

#include "engine/render/pixel_rect.h"

namespace soffit {

class SeamLabels {
 public:
  static constexpr int64_t kTile = 64;  // cells per tile side

  SeamLabels() = default;
  // A layer of -1 labels over a canvas of `canvas_width` x `canvas_height` pixels, `scale`
  // canvas pixels per cell (a power of two, 1 to 256).
  SeamLabels(int64_t canvas_width, int64_t canvas_height, int scale);

  int scale() const { return scale_; }
  int64_t cells_x() const { return cells_x_; }
  int64_t cells_y() const { return cells_y_; }
  // The canvas coordinate of the centre of cell index `c` (either axis).
  double CellCentre(int64_t c) const { return double(scale_) * double(c) + (scale_ - 1) / 2.0; }

  // The label of a cell; -1 outside the layer or where unset.
  int32_t at(int64_t cx, int64_t cy) const {
    if (cx < 0 || cy < 0 || cx >= cells_x_ || cy >= cells_y_) return -1;
    const std::vector<int32_t>& t =
        tiles_[static_cast<size_t>((cy / kTile) * tiles_x_ + cx / kTile)];
    return t.empty() ? -1 : t[static_cast<size_t>((cy % kTile) * kTile + cx % kTile)];
  }
  // Sets a cell inside the layer (checked).
  void Set(int64_t cx, int64_t cy, int32_t label);

  // Bytes held by the allocated tiles.
  int64_t bytes() const;
  // Bytes the layer would hold with every tile allocated (for memory plans).
  static int64_t MaxBytes(int64_t canvas_width, int64_t canvas_height, int scale);

  // Rewrites `owner` (positions in `images`, per pixel of `rect`, as SeamOwner::Assign wrote
  // them) by the rule above. `images` ascend; `valid` holds their validity over `rect`.
  void Apply(const PixelRect& rect, const std::vector<int>& images,
             const std::vector<const uint8_t*>& valid, int32_t* owner) const;

 private:
  int scale_ = 1;
  int64_t cells_x_ = 0, cells_y_ = 0, tiles_x_ = 0, tiles_y_ = 0;
  std::vector<std::vector<int32_t>> tiles_;
};

}  // namespace soffit
