// Crack polylines for a whole canvas from the skeleton pieces of its tiles: pieces are
// joined where a crack crosses a tile border, grouped into cracks (connected skeletons), and
// simplified; each polyline has its length and mean width, and the set is written as GeoJSON
// in canvas pixels and in surface metres.
//
// Joining: a piece's open end (crack_skeleton.h) is joined to the open end of a piece of a
// neighbouring tile on an 8-adjacent pixel when that pairing is unique; where several pieces
// meet at a tile border (a junction on the border) they stay separate polylines of the same
// crack. A crack is a connected set of skeleton pixels (8-adjacency): the same set whatever
// the tiling, since the skeleton is.
//
// Thread safety: Add() may be called from any number of threads at once (a mutex); Finish()
// once, after every Add(). Memory: the pieces' pixels (about 16 bytes per skeleton pixel)
// until Finish(), then the simplified polylines: vector data, proportional to crack length,
// not to the canvas.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

#include "engine/crack/crack_skeleton.h"
#include "io/status.h"

namespace soffit {

struct CrackPolyline {
  int64_t id = 0;
  int64_t crack = 0;                    // cracks are numbered 0..crack_count-1
  std::vector<Eigen::Vector2d> points;  // canvas pixel centres
  double length_px = 0;
  double mean_width_px = 0;
  int64_t pixels = 0;  // skeleton pixels behind it
};

struct CrackPolylineSet {
  std::vector<CrackPolyline> polylines;
  int64_t crack_count = 0;
};

class CrackPolylineCollector {
 public:
  void Add(std::vector<SkeletonPiece> pieces);
  // Joins, groups and simplifies (Douglas-Peucker with `simplify_px`); polylines shorter than
  // `min_length_px` are dropped (spurs of the skeleton at junctions).
  CrackPolylineSet Finish(double simplify_px = 1.0, double min_length_px = 0.0);

 private:
  std::mutex mutex_;
  std::vector<SkeletonPiece> pieces_;
};

// How canvas pixels map to the surface: u = origin_u + x * mm_per_pixel / 1000, likewise v.
struct SurfaceFrame {
  double mm_per_pixel = 0.5;
  double origin_u_m = 0;
  double origin_v_m = 0;
  Eigen::Vector2d UvFromCanvas(const Eigen::Vector2d& p) const {
    return {origin_u_m + p.x() * mm_per_pixel * 1e-3, origin_v_m + p.y() * mm_per_pixel * 1e-3};
  }
};

enum class GeoJsonCoordinates { kCanvasPixels, kSurfaceMetres };

// Writes a GeoJSON FeatureCollection of LineStrings (one per polyline) with properties id,
// crack, length_mm, mean_width_mm, and a foreign member "soffit" naming the coordinates.
Status WriteCrackGeoJson(const std::filesystem::path& path, const CrackPolylineSet& set,
                         const SurfaceFrame& frame, GeoJsonCoordinates coordinates);

}  // namespace soffit
