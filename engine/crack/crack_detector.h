// STRUM crack detection on the block grid: features of every block of a region, their
// classification, block labels from a truth mask (for training and evaluation), and the
// whole-image path that crack-train, crack-eval and the tests use.
//
// The block grid is anchored at the canvas origin: block (bx, by) covers pixels
// [bx * b, bx * b + b) x [by * b, by * b + b), clipped at the canvas's right and bottom
// edges (a clipped block narrower than 3 px is skipped). A block's result depends only on the
// canvas (extended by clamping) around it, so a canvas processed in tiles (crack_mapper.h)
// and the same canvas processed whole give the same blocks.
//
// Thread safety: pure functions; AnalyzeImage runs blocks in parallel on the caller's TBB
// arena. Memory: the planes of the region (24 bytes per pixel) and ~100 bytes per block.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/crack/block_features.h"
#include "engine/crack/crack_classifier.h"
#include "engine/crack/crack_mask.h"
#include "engine/crack/crack_planes.h"

namespace soffit {

struct CrackBlock {
  int64_t bx = 0, by = 0;  // block grid position
  int w = 0, h = 0;        // pixels (block_size, or less at the canvas edge)
  BlockFeatures features;
  float score = 0;
  bool crack = false;

  int64_t x0(int block_size) const { return bx * block_size; }
  int64_t y0(int block_size) const { return by * block_size; }
};

struct BlockGrid {
  int block_size = 15;
  int64_t blocks_x = 0, blocks_y = 0;
  static BlockGrid For(int64_t width, int64_t height, int block_size);
};

// A grey region of the canvas ready for ComputeCrackPlanes: [x0, x0 + w) x [y0, y0 + h) with
// x0, y0, w and h multiples of kCrackPyramidAlign, covering `rect` plus kCrackHalo each side.
struct PlaneRegion {
  int64_t x0 = 0, y0 = 0;
  int w = 0, h = 0;
  static PlaneRegion Around(int64_t x, int64_t y, int64_t w, int64_t h);
};

// Features of the blocks [bx0, bx1) x [by0, by1) (clipped to the canvas grid) from the planes
// of `region`, which must cover them plus the features' reach.
std::vector<CrackBlock> AnalyzeBlocks(const CrackPlanes& planes, const PlaneRegion& region,
                                      int64_t canvas_w, int64_t canvas_h, int64_t bx0, int64_t by0,
                                      int64_t bx1, int64_t by1, const CrackFeatureOptions& options);

// Scores every valid block and sets `crack` (score >= threshold; a negative threshold means
// the classifier's own).
void ClassifyBlocks(const CrackClassifier& classifier, double threshold,
                    std::vector<CrackBlock>* blocks);

// Hysteresis on a window of the block grid (w x h blocks, row-major): a block is a crack when
// its score reaches `high`, or when it reaches `low` and is 8-adjacent to a crack block, grown
// `steps` times. Invalid blocks are never cracks. The result for a block depends on the blocks
// within `steps` of it only, so a window of the grid with a margin of `steps` blocks is exact
// in its interior.
void ApplyHysteresis(const float* score, const uint8_t* valid, int w, int h, double high,
                     double low, int steps, uint8_t* crack);

// Copies [region] of a grey image (uint8, rows `stride` bytes apart) into floats, clamping
// outside the image.
std::vector<float> ExtractRegion(const uint8_t* grey, int64_t width, int64_t height, int64_t stride,
                                 const PlaneRegion& region);

// Every block of a whole grey image (the image is the canvas).
std::vector<CrackBlock> AnalyzeImage(const uint8_t* grey, int width, int height, int64_t stride,
                                     const CrackFeatureOptions& options);

// Classifies the blocks of a whole image (AnalyzeImage's grid) with hysteresis.
void ClassifyImageBlocks(const CrackClassifier& classifier, double high, double low, int steps,
                         int64_t width, int64_t height, int block_size,
                         std::vector<CrackBlock>* blocks);

enum class BlockLabel : uint8_t { kBackground = 0, kCrack = 1, kAmbiguous = 2 };

struct BlockLabelOptions {
  // A block is a crack sample when at least `min_on_fraction` of its pyramid line's samples
  // lie within `line_tolerance_px` of a truth crack pixel ("its fitted line lies on mask
  // pixels"); a background sample when no truth crack pixel lies in the block or within
  // `margin_px` of it; otherwise ambiguous (a crack the line missed: left out of training
  // and of the block-level scores, and counted by the pixel-level scores).
  double line_tolerance_px = 1.5;
  double min_on_fraction = 0.6;
  int margin_px = 1;
};

// Labels of `blocks` from a truth mask of the canvas: 255 crack, 0 background, any other value
// "uncertain" (a crack too faint to call either way: a block touching one is not background,
// and a line on one is not on a crack).
std::vector<BlockLabel> LabelBlocks(const std::vector<CrackBlock>& blocks, int block_size,
                                    const uint8_t* truth, int width, int height, int64_t stride,
                                    const BlockLabelOptions& options);

// The crack mask of a whole image from its classified blocks: segments drawn, then cleaned.
std::vector<uint8_t> RenderImageMask(const std::vector<CrackBlock>& blocks, int block_size,
                                     int width, int height, const CrackMaskOptions& options);

}  // namespace soffit
