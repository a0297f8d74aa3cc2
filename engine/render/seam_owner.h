// SeamOwner: which image owns each canvas pixel, by the nearest-feature rule.
//
// A pixel's owner is, among the images with a valid sample there (engine/render/
// tile_warper.h), the one whose footprint border (engine/render/footprint_index.h) is
// farthest from the pixel, in canvas pixels; ties go to the lowest image index. That is a
// Voronoi-like partition: seams run midway through overlaps, as far as possible from every
// frame edge, where vignetting, distortion residue and registration error are smallest.
// The rule is pointwise (it reads only the pixel's position and which images are valid
// there), so two tiles computing the same pixel always agree, without talking to each other
// and whatever the tile size. Owners form a partition of the covered pixels: exactly one
// owner where some image is valid, none elsewhere.
//
// Cost: only pixels with two or more valid images need distances. The rectangle is worked in
// blocks of 32 x 32 pixels; for each block and image, the border edges that can be nearest to
// some point of the block are selected first (an edge whose distance to the block exceeds the
// smallest over edges of their farthest distance to a block corner can never be nearest,
// since distance to a segment is convex), which leaves one to three edges per image; the
// minimum over the kept edges is exactly the minimum over all of them, so the selection never
// changes a result.
//
// Graph-cut seams (engine/render/graph_cut_seams.h) start from this rule on a reduced canvas
// and, at full resolution, fall back to it where their labels name no valid image.
//
// Thread safety: immutable; Assign is const and may run on any number of threads, each with
// its own Scratch. Memory: the Scratch (the kept edges, a few per image).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/render/footprint_index.h"
#include "engine/render/pixel_rect.h"

namespace soffit {

class SeamOwner {
 public:
  struct Edge {
    Eigen::Vector2d a, b;
  };
  struct Scratch {
    std::vector<std::vector<Edge>> edges;  // kept border edges, per layer
    std::vector<char> present;             // layers valid somewhere in the block
    std::vector<double> lower, upper;      // per layer, bounds of its border distance there
    std::vector<double> row_distance;      // per layer, its border distance along a block row
    std::vector<uint8_t> row_need;         // the row's pixels that need distances
  };

  // `index` must outlive the owner.
  explicit SeamOwner(const FootprintIndex* index) : index_(index) {}

  // For `rect` and the layers `images` (placed images, in ascending order) with their
  // validity masks over `rect` (row-major, 1 = valid): writes, per pixel, the position in
  // `images` of the owner, or -1 where no layer is valid.
  void Assign(const PixelRect& rect, const std::vector<int>& images,
              const std::vector<const uint8_t*>& valid, Scratch* scratch, int32_t* owner) const;

  // Distance from canvas point (x, y) to image `image`'s footprint border, over every edge
  // (the reference the pruned computation must match).
  double BorderDistance(int image, double x, double y) const;

 private:
  // One block of `rect` (owner and valid are indexed by rect's pixels).
  void AssignBlock(const PixelRect& rect, const PixelRect& block, const std::vector<int>& images,
                   const std::vector<const uint8_t*>& valid, Scratch* scratch,
                   int32_t* owner) const;

  const FootprintIndex* index_;
};

}  // namespace soffit
