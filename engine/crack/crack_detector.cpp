#include "engine/crack/crack_detector.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "engine/check.h"

namespace soffit {
namespace {

int64_t FloorTo(int64_t v, int64_t m) { return (v >= 0 ? v / m : -((-v + m - 1) / m)) * m; }
int64_t CeilTo(int64_t v, int64_t m) { return -FloorTo(-v, m); }

constexpr int kMinBlockSide = 3;

}  // namespace

BlockGrid BlockGrid::For(int64_t width, int64_t height, int block_size) {
  BlockGrid g;
  g.block_size = block_size;
  // A last partial column or row of blocks counts when it is at least kMinBlockSide wide.
  g.blocks_x = width / block_size + (width % block_size >= kMinBlockSide ? 1 : 0);
  g.blocks_y = height / block_size + (height % block_size >= kMinBlockSide ? 1 : 0);
  return g;
}

PlaneRegion PlaneRegion::Around(int64_t x, int64_t y, int64_t w, int64_t h) {
  PlaneRegion r;
  r.x0 = FloorTo(x - kCrackHalo, kCrackPyramidAlign);
  r.y0 = FloorTo(y - kCrackHalo, kCrackPyramidAlign);
  r.w = static_cast<int>(CeilTo(x + w + kCrackHalo, kCrackPyramidAlign) - r.x0);
  r.h = static_cast<int>(CeilTo(y + h + kCrackHalo, kCrackPyramidAlign) - r.y0);
  return r;
}

std::vector<CrackBlock> AnalyzeBlocks(const CrackPlanes& planes, const PlaneRegion& region,
                                      int64_t canvas_w, int64_t canvas_h, int64_t bx0, int64_t by0,
                                      int64_t bx1, int64_t by1, const CrackFeatureOptions& o) {
  const int b = o.block_size;
  const BlockGrid grid = BlockGrid::For(canvas_w, canvas_h, b);
  bx0 = std::max<int64_t>(bx0, 0);
  by0 = std::max<int64_t>(by0, 0);
  bx1 = std::min(bx1, grid.blocks_x);
  by1 = std::min(by1, grid.blocks_y);
  std::vector<CrackBlock> blocks;
  if (bx1 <= bx0 || by1 <= by0) return blocks;
  blocks.resize(static_cast<size_t>((bx1 - bx0) * (by1 - by0)));
  const int64_t nx = bx1 - bx0;
  tbb::parallel_for(int64_t{0}, static_cast<int64_t>(blocks.size()), [&](int64_t i) {
    CrackBlock& blk = blocks[i];
    blk.bx = bx0 + i % nx;
    blk.by = by0 + i / nx;
    const int64_t x = blk.bx * b, y = blk.by * b;
    blk.w = static_cast<int>(std::min<int64_t>(b, canvas_w - x));
    blk.h = static_cast<int>(std::min<int64_t>(b, canvas_h - y));
    const int64_t rx = x - region.x0, ry = y - region.y0;
    SOFFIT_CHECK(rx >= 0 && ry >= 0 && rx + blk.w <= region.w && ry + blk.h <= region.h,
                 "block (" << blk.bx << ", " << blk.by << ") outside its plane region");
    blk.features = ComputeBlockFeatures(planes, static_cast<int>(rx), static_cast<int>(ry), blk.w,
                                        blk.h, o, BlockSeed(blk.bx, blk.by));
  });
  return blocks;
}

void ClassifyBlocks(const CrackClassifier& classifier, double threshold,
                    std::vector<CrackBlock>* blocks) {
  std::vector<FeatureVector> f;
  std::vector<size_t> index;
  for (size_t i = 0; i < blocks->size(); ++i) {
    if ((*blocks)[i].features.valid) {
      f.push_back((*blocks)[i].features.values);
      index.push_back(i);
    }
  }
  std::vector<float> scores(f.size());
  classifier.Score(f, scores);
  const double t = threshold >= 0 ? threshold : classifier.threshold();
  for (CrackBlock& blk : *blocks) {
    blk.score = 0;
    blk.crack = false;
  }
  for (size_t k = 0; k < index.size(); ++k) {
    CrackBlock& blk = (*blocks)[index[k]];
    blk.score = scores[k];
    blk.crack = scores[k] >= t;
  }
}

void ApplyHysteresis(const float* score, const uint8_t* valid, int w, int h, double high,
                     double low, int steps, uint8_t* crack) {
  const size_t n = static_cast<size_t>(w) * h;
  for (size_t i = 0; i < n; ++i) crack[i] = valid[i] && score[i] >= high ? 1 : 0;
  if (low >= high) return;
  std::vector<uint8_t> next(crack, crack + n);
  for (int step = 0; step < steps; ++step) {
    bool grew = false;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const size_t i = static_cast<size_t>(y) * w + x;
        if (crack[i] || !valid[i] || score[i] < low) continue;
        bool linked = false;
        for (int dy = -1; dy <= 1 && !linked; ++dy) {
          for (int dx = -1; dx <= 1 && !linked; ++dx) {
            const int xx = x + dx, yy = y + dy;
            linked = xx >= 0 && yy >= 0 && xx < w && yy < h && crack[yy * w + xx];
          }
        }
        if (linked) {
          next[i] = 1;
          grew = true;
        }
      }
    }
    if (!grew) break;
    std::copy(next.begin(), next.end(), crack);
  }
}

void ClassifyImageBlocks(const CrackClassifier& classifier, double high, double low, int steps,
                         int64_t width, int64_t height, int block_size,
                         std::vector<CrackBlock>* blocks) {
  ClassifyBlocks(classifier, high, blocks);
  const BlockGrid g = BlockGrid::For(width, height, block_size);
  SOFFIT_CHECK(static_cast<int64_t>(blocks->size()) == g.blocks_x * g.blocks_y,
               "ClassifyImageBlocks needs every block of the image");
  std::vector<float> score(blocks->size());
  std::vector<uint8_t> valid(blocks->size()), crack(blocks->size());
  for (size_t i = 0; i < blocks->size(); ++i) {
    score[i] = (*blocks)[i].score;
    valid[i] = (*blocks)[i].features.valid ? 1 : 0;
  }
  ApplyHysteresis(score.data(), valid.data(), static_cast<int>(g.blocks_x),
                  static_cast<int>(g.blocks_y), high, low, steps, crack.data());
  for (size_t i = 0; i < blocks->size(); ++i) (*blocks)[i].crack = crack[i] != 0;
}

std::vector<float> ExtractRegion(const uint8_t* grey, int64_t width, int64_t height, int64_t stride,
                                 const PlaneRegion& r) {
  std::vector<float> out(static_cast<size_t>(r.w) * r.h);
  for (int y = 0; y < r.h; ++y) {
    const int64_t sy = std::clamp<int64_t>(r.y0 + y, 0, height - 1);
    const uint8_t* src = grey + sy * stride;
    float* dst = out.data() + static_cast<size_t>(y) * r.w;
    for (int x = 0; x < r.w; ++x) dst[x] = src[std::clamp<int64_t>(r.x0 + x, 0, width - 1)];
  }
  return out;
}

std::vector<CrackBlock> AnalyzeImage(const uint8_t* grey, int width, int height, int64_t stride,
                                     const CrackFeatureOptions& options) {
  const PlaneRegion region = PlaneRegion::Around(0, 0, width, height);
  const std::vector<float> pixels = ExtractRegion(grey, width, height, stride, region);
  const CrackPlanes planes = ComputeCrackPlanes(pixels.data(), region.w, region.h, region.w);
  const BlockGrid grid = BlockGrid::For(width, height, options.block_size);
  return AnalyzeBlocks(planes, region, width, height, 0, 0, grid.blocks_x, grid.blocks_y, options);
}

std::vector<BlockLabel> LabelBlocks(const std::vector<CrackBlock>& blocks, int block_size,
                                    const uint8_t* truth, int width, int height, int64_t stride,
                                    const BlockLabelOptions& o) {
  std::vector<BlockLabel> labels(blocks.size(), BlockLabel::kAmbiguous);
  const int reach = static_cast<int>(std::ceil(o.line_tolerance_px));
  const double tol2 = o.line_tolerance_px * o.line_tolerance_px;
  auto any_at = [&](int64_t x, int64_t y) {
    return x >= 0 && y >= 0 && x < width && y < height && truth[y * stride + x] != 0;
  };
  auto on = [&](int64_t x, int64_t y) {
    return x >= 0 && y >= 0 && x < width && y < height && truth[y * stride + x] == 255;
  };
  for (size_t i = 0; i < blocks.size(); ++i) {
    const CrackBlock& blk = blocks[i];
    const int64_t x0 = blk.x0(block_size), y0 = blk.y0(block_size);
    bool any = false;
    for (int64_t y = y0 - o.margin_px; y < y0 + blk.h + o.margin_px && !any; ++y) {
      for (int64_t x = x0 - o.margin_px; x < x0 + blk.w + o.margin_px && !any; ++x) {
        any = any_at(x, y);
      }
    }
    if (!any) {
      labels[i] = BlockLabel::kBackground;
      continue;
    }
    if (!blk.features.valid) continue;
    const CrackSegment& s = blk.features.pyramid_line;
    const int n = std::max(2, static_cast<int>(std::ceil(s.length())) + 1);
    int hits = 0;
    for (int k = 0; k < n; ++k) {
      const double t = static_cast<double>(k) / (n - 1);
      const double px = x0 + s.x0 + t * (s.x1 - s.x0), py = y0 + s.y0 + t * (s.y1 - s.y0);
      bool hit = false;
      const int64_t cx = std::llround(px), cy = std::llround(py);
      for (int64_t y = cy - reach; y <= cy + reach && !hit; ++y) {
        for (int64_t x = cx - reach; x <= cx + reach && !hit; ++x) {
          hit = on(x, y) && (x - px) * (x - px) + (y - py) * (y - py) <= tol2;
        }
      }
      hits += hit ? 1 : 0;
    }
    if (hits >= o.min_on_fraction * n) labels[i] = BlockLabel::kCrack;
  }
  return labels;
}

std::vector<uint8_t> RenderImageMask(const std::vector<CrackBlock>& blocks, int block_size,
                                     int width, int height, const CrackMaskOptions& options) {
  std::vector<uint8_t> mask(static_cast<size_t>(width) * height, 0);
  for (const CrackBlock& blk : blocks) {
    if (!blk.crack) continue;
    DrawCrackSegment(blk.features.pyramid_line, blk.features.width_px, blk.x0(block_size),
                     blk.y0(block_size), 0, 0, mask.data(), width, height, width);
  }
  CleanCrackMask(mask.data(), width, height, width, options, WindowEdges{});
  return mask;
}

}  // namespace soffit
