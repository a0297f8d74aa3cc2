// Graph-cut seams: owners placed by minimum cuts through the overlaps on a reduced canvas, so
// that seams avoid strong structure (cracks, joints, edges) and colour differences, computed
// once before rendering and kept as a tiled label layer (engine/render/seam_labels.h) that
// every tile reads.
//
// Method. The canvas is reduced by `scale` (canvas pixels per cell, a power of two): each
// image is warped onto the reduced canvas (the caller's ReducedWarp; the renderer's goes
// through a TileWarper over ScaledAlignment(), which samples the image's MIP level for that
// scale, so reading it costs about 1 / scale^2 of a full render). Cells first get the
// nearest-feature owner of the reduced canvas (SeamOwner over the reduced footprints). Then,
// for every pair of images whose footprints overlap, in ascending order (a, b):
//   - the cells labelled a or b inside the intersection of their bounding boxes (grown by two
//     cells) become graph nodes; those where both are valid are free, those where only a (b)
//     is valid are tied to the source (sink) with infinite capacity; cells of other labels are
//     left out, so a cut never moves a third image's seams;
//   - each pair of 4-neighbouring nodes is joined by a capacity
//         1 + colour_weight * d / mean(d) + gradient_weight * (g / mean(g))^2
//           + centre_weight * (1 - m / max(m))
//     with d the mean absolute difference of the two images' (square-root encoded) colour at
//     the two cells and g the larger gradient magnitude of either image's brightness there
//     (taken at twice the cells' resolution, the largest of a cell's four: a crack a few
//     pixels wide all but vanishes in a cell's mean, not in its sharpest sub-cell),
//     both normalised by their means over the free cells so the weights are scale-free; the
//     square makes a crack or an edge, a few times the texture's typical gradient, far dearer
//     to cross than a detour through plain texture. m is the distance to the nearer of the two
//     footprint borders (0 at terminal cells): where nothing else decides, the cut runs
//     mid-overlap, as the nearest-feature seam does, away from the frame edges where
//     vignetting, distortion residue and misregistration are largest;
//   - a minimum cut (Boykov-Kolmogorov max-flow, OpenCV's header-only GCGraph, integer
//     capacities) splits the free cells between a (source side) and b.
// A pair is skipped when one side has no terminal cell (the other image covers it entirely
// there: a cut would hand it everything). Every step is deterministic and serial, so the
// labels, and therefore the canvas, do not depend on threads or tiles.
//
// Memory: the label layer (SeamLabels::bytes(), at most 4 bytes per cell), and while a pair
// is cut, its two images warped at the cells' scale and at half of it, and the graph (about
// 100 bytes per node), over the pair's overlap box.
//
// Thread safety: FindGraphCutSeams is reentrant; it calls `warp` from the calling thread only.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "engine/align/alignment.h"
#include "engine/render/pixel_rect.h"
#include "engine/render/seam_labels.h"
#include "engine/render/tile_warper.h"
#include "io/camera.h"
#include "io/status.h"

namespace soffit {

struct GraphCutSeamOptions {
  int scale = 0;                 // canvas pixels per cell, a power of two in [1, 256]; 0: auto
  double colour_weight = 1.0;    // cost of colour difference along a seam (>= 0)
  double gradient_weight = 1.0;  // cost of crossing structure (>= 0)
  double centre_weight = 1.0;    // cost of running near a frame edge rather than mid-overlap
  // The automatic scale grows until the label layer has at most this many cells.
  int64_t max_cells = int64_t{1} << 24;
  Status Check() const;
};

struct GraphCutSeamSummary {
  int scale = 0;
  int64_t cells_x = 0, cells_y = 0;
  int pairs = 0;           // overlapping footprint pairs
  int pairs_cut = 0;       // pairs with free cells and terminals on both sides
  int64_t free_cells = 0;  // cells both images of a pair could own, summed over pairs
  int64_t relabels = 0;    // label changes the cuts made (a cell may change twice)
  int64_t label_bytes = 0;
  double seconds = 0;
};

// The automatic scale: the largest power of two at most overlap_px / 16 (so a typical overlap
// is at least 16 cells wide), 1 to 64, then doubled (up to 256) until the layer over the
// canvas has at most options.max_cells cells.
int AutoSeamScale(double overlap_px, int64_t canvas_width, int64_t canvas_height,
                  const GraphCutSeamOptions& options);

// The alignment of the canvas reduced by `scale`: canvas_from_image composed with the map
// from canvas pixels to cells (cell c's centre at canvas s c + (s - 1) / 2), the canvas size
// rounded up.
Alignment ScaledAlignment(const Alignment& alignment, int scale);

// Image `image` warped over `cells`, a rectangle of the canvas reduced by `scale`, as
// TileWarper::Warp gives it for ScaledAlignment(alignment, scale). The finder asks for its
// scale and, for the gradients, half of it.
using ReducedWarp =
    std::function<Status(int image, int scale, const PixelRect& cells, WarpedLayer* out)>;

// Labels for the placed images of `alignment` (cameras indexed by AlignedImage::camera) at
// `scale`; `summary` may be null.
Result<SeamLabels> FindGraphCutSeams(const Alignment& alignment, const std::vector<Camera>& cameras,
                                     int scale, const ReducedWarp& warp,
                                     const GraphCutSeamOptions& options,
                                     GraphCutSeamSummary* summary = nullptr);

}  // namespace soffit
