// FootprintIndex: where each placed image lands on the canvas, and which images touch a
// canvas rectangle.
//
// A footprint is the image's frame border on the canvas: the border of the pixel-centre
// rectangle [0, w-1] x [0, h-1] (the samples a warp can interpolate without leaving the frame,
// engine/render/tile_warper.h), sampled `samples_per_side` times per side, undistorted
// (Camera::UndistortPixel) and mapped by canvas_from_image. Lens distortion bends the sides,
// so the polygon is simple but not always convex; 16 samples per side keep it within a small
// fraction of a pixel of the true curve for inspection lenses. Vertices run in frame order
// (top side left to right, then down the right side, ...).
//
// Index: a uniform grid of square cells over the canvas, each listing the images whose
// footprint bounding box meets it (compressed rows: one offset per cell, one id per entry).
// Query(rect) visits the cells under the rectangle, then keeps the images whose polygon,
// grown by `margin_px`, really meets it: O(c + k log k) for c cells and k candidates, where
// the cell size is chosen near half a footprint so that c stays small for tile-sized
// rectangles. The margin makes "touches" conservative: a query never misses an image that has
// a valid sample in the rectangle, which tile independence relies on (a tile skipped because
// no image touches it must be empty under any tiling).
//
// Memory: the polygons (about 1 KiB per image at 16 samples per side) and the grid (4 bytes
// per cell plus 4 per cell-image entry; at most kMaxCells cells). Thread safety: immutable
// after Build; every const method may be called from any number of threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/align/alignment.h"
#include "engine/render/pixel_rect.h"
#include "io/camera.h"
#include "io/status.h"

namespace soffit {

struct FootprintIndexOptions {
  int samples_per_side = 16;  // border samples per frame side (>= 2)
  double margin_px = 1.0;     // how much a query grows each polygon, canvas pixels (>= 0)
  Status Check() const;
};

struct Footprint {
  int image = -1;                                     // index into Alignment::images
  std::vector<Eigen::Vector2d> polygon;               // canvas pixels, closed implicitly
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;  // bounding box of the polygon
  double area_px = 0;                                 // polygon area, canvas pixels
  // Canvas pixels per source pixel at the frame centre (sqrt of the mapping's Jacobian
  // determinant): below 1 the canvas is coarser than the image.
  double canvas_per_image_px = 1;
};

class FootprintIndex {
 public:
  static constexpr int64_t kMaxCells = int64_t{1} << 22;

  // Builds the footprints of every placed image of `alignment` (cameras indexed by
  // AlignedImage::camera). Fails, naming the image, when a camera index is out of range or a
  // border point maps to infinity or behind the canvas (a homography that sees the horizon).
  static Result<FootprintIndex> Build(const Alignment& alignment,
                                      const std::vector<Camera>& cameras,
                                      const FootprintIndexOptions& options = {});

  // Images (indices into Alignment::images, ascending) whose footprint grown by margin_px
  // meets the closed rectangle [x, x_end] x [y, y_end]. `out` is overwritten.
  void Query(const PixelRect& rect, std::vector<int>* out) const;

  // The footprint of placed image `image`; null for an unplaced one.
  const Footprint* footprint(int image) const;
  const std::vector<Footprint>& footprints() const { return footprints_; }
  const FootprintIndexOptions& options() const { return options_; }
  int64_t cell_size() const { return cell_; }

  // Overlap widths of neighbouring footprints: for every pair whose polygons overlap, the
  // smaller side of the intersection of their bounding boxes, in canvas pixels, ascending.
  std::vector<double> OverlapWidths() const;

  // Whether the closed polygon meets the closed rectangle grown by `margin`.
  static bool PolygonMeetsRect(const std::vector<Eigen::Vector2d>& polygon, double x0, double y0,
                               double x1, double y1);

 private:
  FootprintIndexOptions options_;
  std::vector<Footprint> footprints_;  // placed images only, ascending image index
  std::vector<int> slot_of_image_;     // image index -> position in footprints_, or -1
  int64_t cell_ = 256;
  int64_t origin_x_ = 0, origin_y_ = 0;  // canvas pixel of cell (0, 0)'s corner
  int64_t cells_x_ = 0, cells_y_ = 0;
  std::vector<uint32_t> cell_begin_;  // cells_x_ * cells_y_ + 1 offsets into cell_slots_
  std::vector<int32_t> cell_slots_;   // positions in footprints_
};

}  // namespace soffit
