// Two-stage multi-band blending: the coarse bands blended once over the whole canvas at a
// low resolution, the fine bands per tile with a small halo (engine/blend/multiband_blender.h,
// CoarseTop).
//
// Why: a band's transition is about 4 x 2^band pixels wide, so exposure differences need many
// bands (the coarsest averaging over whole frames), but a tile's halo grows as 3 x 2^bands:
// with 8 bands a 512-pixel tile would read 2048 x 2048 pixels. Split at level F: the tiles
// blend bands 0 .. F-1 with halo 3 x 2^F; the levels from F down are blended once, here, on
// the canvas reduced 2^F times (1/256 of its pixels at F = 4), with any number of bands.
//
// Exactness. At level F each layer is represented by box means: node j of level F averages
// the layer's valid pixels in [j 2^F - 2^(F-1), j 2^F + 2^(F-1)) (both axes), an aligned
// partition of the canvas, so every tile computes the same means as this stage. A tile's
// band F-1 is G_{F-1} - EXPAND(box means) and its top is this stage's result, so where one
// layer alone carries weight the bands telescope to that layer exactly (to float rounding).
// Here the level-F layers (colour: the box means; valid: any valid pixel in the box; seam
// weight: the caller's owner indicator at the node, smoothed by one binomial (1 4 6 4 1)/16
// pass to match the transition a Gaussian pyramid would give at that level, times the valid
// fraction) are blended multi-band over the whole node canvas. The seams of the coarse
// stage are thus the owners at the nodes, the tiles' those of the pixels: the same rule at
// two resolutions.
//
// The extension. The coarse bands' weights reach far past a layer's seams (about 2^(k+1)
// nodes at coarse band k), often past its footprint; where the layer has no data its
// normalised pyramid extrapolates its own content, a different patch of the surface from
// what its neighbours show there, and the blend mixes the two: identical layers would not
// give the surface back. So each layer is first extended `extension` nodes past its data
// with the mosaic's content at its own exposure: the composite (the owners' box means) times
// the layer's ratio to it, the ratio taken where it has data and carried outwards ring by
// ring (each node the mean of its 4-neighbours in the rings before). Identical layers then
// agree wherever the extension reaches, and layers of different exposure differ by their
// exposure alone, which the coarse bands blend smoothly. A layer's own nodes are unchanged,
// so where it alone has weight the result is still its box means.
//
// Memory: per layer its nodes (20 bytes each: 1/256 of its pixels at F = 4), the node
// canvas's result (12 bytes per node, where the extension's composite was) and, while
// blending, the blender's scratch over the node canvas (MultiBandBlender::ScratchBytes) plus
// two layers' arrays over their nodes grown by the extension (CoarseStageBytes).
// Thread safety: a CoarseLayerMeans is filled by one thread; different layers' in parallel.
// BlendCoarseBands runs on the calling thread and the TBB threads it may use: the composite
// row by row, two layers prepared at once while the session adds them one by one, in their
// order, so the result has the same bits on any number of threads.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "engine/blend/multiband_blender.h"

namespace soffit {

// One layer's level-F box means over the nodes its canvas rectangle reaches. The tiles read
// `rgb` only (UseBoxMeans, FillAloneTop), so a caller may free `coverage` and `weight` once the
// coarse stage is done (soffit blend does).
struct CoarseLayer {
  int64_t node_x = 0, node_y = 0;    // first node
  int64_t nodes_w = 0, nodes_h = 0;  // nodes covered
  std::vector<float> rgb;            // mean valid colour, 3 per node (0 where none valid)
  std::vector<float> coverage;       // valid pixels / 4^F per node
  std::vector<float> weight;         // the caller's seam indicator per node (0 or 1)
  float coverage_at(int64_t nx, int64_t ny) const {
    if (nx < node_x || ny < node_y || nx >= node_x + nodes_w || ny >= node_y + nodes_h) return 0;
    return coverage[static_cast<size_t>((ny - node_y) * nodes_w + nx - node_x)];
  }
};

// The nodes of level `level` (>= 1) whose boxes a layer covering canvas pixels [x0, x0 +
// width) x [y0, y0 + height) reaches: a CoarseLayer's node_* and nodes_*, its arrays empty.
CoarseLayer CoarseLayerShape(int64_t x0, int64_t y0, int64_t width, int64_t height, int level);

// Accumulates a layer's rows into its box means. Memory: 32 bytes per node while it
// accumulates, plus 16 per layer column for 8-bit RGBA rows (AddSamples).
class CoarseLayerMeans {
 public:
  // The layer covers canvas pixels [x0, x0 + width) x [y0, y0 + height); level F >= 1.
  CoarseLayerMeans(int64_t x0, int64_t y0, int64_t width, int64_t height, int level);
  // Canvas row `y` of the layer: `width` pixels of colour (3 floats) and validity.
  void AddRow(int64_t y, const float* rgb, const uint8_t* valid);
  // Canvas row `y` of the layer as stored: `width` pixels of `channels` (4: RGBA, 2: grey and
  // alpha) interleaved samples of 8 or 16 bits (`sixteen`, native order), a pixel valid where
  // its alpha is at least half its range (soffit blend's rule). The colour is summed as the
  // integers it is stored as, and scaled to [0, 1] once per node in Finish(): this is
  // several times cheaper than converting every pixel to floats for AddRow, and the means are
  // the samples' exact means rounded once (AddRow's sums of converted floats can differ from
  // them in the last bit). Either AddRow or AddSamples on one accumulator, not both.
  void AddSamples(int64_t y, const uint8_t* samples, bool sixteen, int channels);
  // The means (the rows may come in any order; each once).
  CoarseLayer Finish();

 private:
  // Calls run(x, end, sums) for each run [x, end) of a row's pixels in one node's box, with
  // that node's 4 sums in node row `node_row`.
  template <typename Run>
  void ForNodeRuns(int64_t node_row, Run&& run);
  template <typename In, int kChannels>
  void AddSampleRow(int64_t y, const In* px);
  void AddRgba8Row(int64_t y, const uint8_t* px);
  void FlushColumns();  // the column sums into their node row's sums

  int64_t x0_, y0_, width_, height_;
  int level_;
  CoarseLayer shape_;
  std::vector<double> sums_;  // 4 per node: colour and valid count (exact: integers / 2^k)
  double sample_scale_ = -1;  // AddSamples: 1 / the samples' range; AddRow: 0; none yet: -1
  // 8-bit RGBA rows: per layer column the sums of R, G, B and the valid count of the rows
  // added since the last flush (`columns_held_`), all in node row `columns_row_`; 16 bytes a
  // column.
  std::vector<uint32_t> columns_;
  int64_t columns_row_ = 0;
  bool columns_held_ = false;
};

// Points `layer` (a two-stage session's input) at `means`' box means (BlendLayer::means), so
// the session reads them instead of summing the layer's pixels again. `means` must outlive
// the Add.
inline void UseBoxMeans(const CoarseLayer& means, BlendLayer* layer) {
  layer->means = means.rgb.data();
  layer->means_x = means.node_x;
  layer->means_y = means.node_y;
  layer->means_w = means.nodes_w;
  layer->means_h = means.nodes_h;
}

// The nodes of level `level` over a canvas: node j's box must meet [0, size).
inline int64_t CoarseNodes(int64_t canvas_size, int level) {
  return BoxMeanNode(canvas_size - 1, level) + 1;
}

// The coarse stage's result: colour per node of the node canvas, and the view a Session takes.
struct CoarseLevel {
  int level = 0;
  int64_t nodes_x = 0, nodes_y = 0;
  std::vector<float> rgb;
  CoarseTop top() const { return CoarseTop{rgb.data(), nodes_x, nodes_y}; }
};

// Blends `layers` (level `level` of a canvas of nodes_x x nodes_y nodes) with `bands` bands,
// each layer extended `extension` nodes past its data (0: not at all; see the top).
CoarseLevel BlendCoarseBands(int64_t nodes_x, int64_t nodes_y, int level, int bands,
                             const std::vector<CoarseLayer>& layers, int extension);

// The extension soffit blend uses for `bands` coarse bands: 2^bands nodes, at most
// 2^kMaxCoarseExtensionLog2 = 256, about as far as the coarsest band's weights reach past a
// seam. Where the weights reach past the extension, a layer's pyramid averages only the part
// of the kernel it covers, so even identical layers stop telescoping: with a cap of 64 the 24
// true-texture layers of bench/blend's synth geometry came back at 46.8 dB at 11 bands
// (8 coarse), 66.2 dB with 256. The cap bounds the work and memory: each layer is blended over
// its nodes grown by the extension on every side (CoarseStageBytes plans it).
constexpr int kMaxCoarseExtensionLog2 = 8;
int CoarseExtensionNodes(int bands);

// The most BlendCoarseBands holds (its result included, the layers' box means not) for
// layers covering the canvas rectangles `rects` ({x0, y0, width, height} in pixels) of a
// canvas_w x canvas_h canvas, at level `level` with `bands` coarse bands and soffit blend's
// extension (CoarseExtensionNodes): for memory plans, before the layers are read.
int64_t CoarseStageBytes(int64_t canvas_w, int64_t canvas_h, int level, int bands,
                         const std::vector<std::array<int64_t, 4>>& rects);

// Where one layer owns every pixel within BlendHaloAligned(level) of an output rectangle, a
// two-stage blend gives there that layer's pixels plus EXPAND^level(coarse result - the
// layer's box means) (its fine bands telescope; Session::AddAlone). This fills `expansion`'s
// top (prepared for the rectangle at level `coarse.level`) with that difference, the box means
// read as 0 where the layer has no valid pixel and the coarse result as 0 off its canvas, as
// a session reads them; expansion->Run() then gives the correction, the same bits AddAlone
// gives. Reentrant (the expansion is the caller's).
void FillAloneTop(const CoarseLevel& coarse, const CoarseLayer& layer, TopExpansion* expansion);

}  // namespace soffit
