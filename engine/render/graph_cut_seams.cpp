#include "engine/render/graph_cut_seams.h"

// OpenCV's Boykov-Kolmogorov max-flow is header-only; it needs core's types and CV_Assert.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc/detail/gcgraph.hpp>
#include <string>

#include "engine/check.h"
#include "engine/render/footprint_index.h"
#include "engine/render/seam_owner.h"

namespace soffit {
namespace {

// Capacities are integers (exact, deterministic flows): costs are scaled by kUnit, and a
// terminal link is kInfinite, more than any cut through a pair's box can cost.
constexpr double kUnit = 16.0;
constexpr int64_t kMaxCapacity = int64_t{1} << 24;
constexpr int64_t kInfinite = int64_t{1} << 50;
// Cells per side of the blocks the nearest-feature labels are computed in.
constexpr int64_t kLabelBlock = 128;

enum NodeKind : uint8_t { kNone = 0, kFree, kSource, kSink };

// The rectangle of cells covering a footprint's bounding box.
PixelRect CellBox(const Footprint& f) {
  const int64_t x0 = static_cast<int64_t>(std::floor(f.min_x));
  const int64_t y0 = static_cast<int64_t>(std::floor(f.min_y));
  const int64_t x1 = static_cast<int64_t>(std::ceil(f.max_x)) + 1;
  const int64_t y1 = static_cast<int64_t>(std::ceil(f.max_y)) + 1;
  return {x0, y0, x1 - x0, y1 - y0};
}

// Brightness (square-root encoded, about perceptual) per cell of a warped layer, 0 where it
// is invalid, and its gradient magnitude: central differences, one-sided at the layer's
// edge, 0 where neither neighbour is valid.
void Gradient(const WarpedLayer& layer, int64_t w, int64_t h, std::vector<float>* luma,
              std::vector<float>* grad) {
  const int64_t n = w * h;
  luma->assign(static_cast<size_t>(n), 0.0f);
  grad->assign(static_cast<size_t>(n), 0.0f);
  for (int64_t k = 0; k < n; ++k) {
    if (!layer.valid[static_cast<size_t>(k)]) continue;
    float s = 0;
    for (int c = 0; c < 3; ++c) {
      s += std::sqrt(std::max(layer.rgb[static_cast<size_t>(k) * 3 + c], 0.0f));
    }
    (*luma)[static_cast<size_t>(k)] = s / 3;
  }
  const auto ok = [&](int64_t x, int64_t y) {
    return x >= 0 && y >= 0 && x < w && y < h && layer.valid[static_cast<size_t>(y * w + x)];
  };
  const auto at = [&](int64_t x, int64_t y) { return (*luma)[static_cast<size_t>(y * w + x)]; };
  const auto diff = [&](int64_t x, int64_t y, int64_t dx, int64_t dy) -> float {
    const bool lo = ok(x - dx, y - dy), hi = ok(x + dx, y + dy);
    if (lo && hi) return (at(x + dx, y + dy) - at(x - dx, y - dy)) * 0.5f;
    if (hi) return at(x + dx, y + dy) - at(x, y);
    if (lo) return at(x, y) - at(x - dx, y - dy);
    return 0.0f;
  };
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) {
      if (!ok(x, y)) continue;
      const float gx = diff(x, y, 1, 0), gy = diff(x, y, 0, 1);
      (*grad)[static_cast<size_t>(y * w + x)] = std::sqrt(gx * gx + gy * gy);
    }
  }
}

// Per-thread buffers of one image's cell gradients.
struct GradientScratch {
  WarpedLayer fine;
  std::vector<float> luma, fine_grad;
};

// The gradient magnitude per cell of `region` (cells of `scale`): the largest of the cell's
// 2 x 2 sub-cells at scale / 2 (the cells themselves at scale 1, from `coarse`).
Status CellGradient(const ReducedWarp& warp, int image, int scale, const PixelRect& region,
                    const WarpedLayer& coarse, GradientScratch* s, std::vector<float>* grad) {
  const int64_t w = region.width, h = region.height;
  if (scale == 1) {
    Gradient(coarse, w, h, &s->luma, grad);
    return Status::Ok();
  }
  const PixelRect fine{2 * region.x, 2 * region.y, 2 * w, 2 * h};
  SOFFIT_RETURN_IF_ERROR(warp(image, scale / 2, fine, &s->fine));
  Gradient(s->fine, fine.width, fine.height, &s->luma, &s->fine_grad);
  grad->assign(static_cast<size_t>(w * h), 0.0f);
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) {
      const float* r0 = s->fine_grad.data() + (2 * y) * fine.width + 2 * x;
      const float* r1 = r0 + fine.width;
      (*grad)[static_cast<size_t>(y * w + x)] = std::max({r0[0], r0[1], r1[0], r1[1]});
    }
  }
  return Status::Ok();
}

}  // namespace

Status GraphCutSeamOptions::Check() const {
  if (scale != 0 && (scale < 1 || scale > 256 || (scale & (scale - 1)) != 0)) {
    return Status::Invalid("seam scale: " + std::to_string(scale) +
                           " is not a power of two in [1, 256] (or 0 for automatic)");
  }
  if (!(colour_weight >= 0) || !(gradient_weight >= 0) || !(centre_weight >= 0)) {
    return Status::Invalid("seam cost weights must be non-negative");
  }
  if (max_cells < 1) return Status::Invalid("seam max_cells must be positive");
  return Status::Ok();
}

int AutoSeamScale(double overlap_px, int64_t canvas_width, int64_t canvas_height,
                  const GraphCutSeamOptions& options) {
  int scale = 1;
  while (scale < 64 && 2.0 * scale * 16 <= overlap_px) scale *= 2;
  const auto cells = [&](int s) {
    return ((canvas_width + s - 1) / s) * ((canvas_height + s - 1) / s);
  };
  while (scale < 256 && cells(scale) > options.max_cells) scale *= 2;
  return scale;
}

Alignment ScaledAlignment(const Alignment& alignment, int scale) {
  Alignment out = alignment;
  const double s = scale;
  Eigen::Matrix3d cells_from_canvas = Eigen::Matrix3d::Identity();
  cells_from_canvas(0, 0) = cells_from_canvas(1, 1) = 1.0 / s;
  cells_from_canvas(0, 2) = cells_from_canvas(1, 2) = -(s - 1) / (2 * s);
  for (AlignedImage& im : out.images) {
    const Eigen::Matrix3d h = cells_from_canvas * im.canvas_from_image;
    im.canvas_from_image = h / h(2, 2);
  }
  out.canvas.width = (alignment.canvas.width + scale - 1) / scale;
  out.canvas.height = (alignment.canvas.height + scale - 1) / scale;
  out.canvas.gsd_m = alignment.canvas.gsd_m * s;
  return out;
}

Result<SeamLabels> FindGraphCutSeams(const Alignment& alignment, const std::vector<Camera>& cameras,
                                     int scale, const ReducedWarp& warp,
                                     const GraphCutSeamOptions& options,
                                     GraphCutSeamSummary* summary) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  GraphCutSeamSummary sum;
  sum.scale = scale;
  SeamLabels labels(alignment.canvas.width, alignment.canvas.height, scale);
  sum.cells_x = labels.cells_x();
  sum.cells_y = labels.cells_y();
  const Alignment reduced = ScaledAlignment(alignment, scale);
  Result<FootprintIndex> index_or = FootprintIndex::Build(reduced, cameras);
  if (!index_or.ok()) return index_or.status();
  const FootprintIndex& index = *index_or;
  const PixelRect layer_rect{0, 0, labels.cells_x(), labels.cells_y()};

  // 1. Nearest-feature labels on the reduced canvas, block by block.
  {
    const SeamOwner nearest(&index);
    SeamOwner::Scratch scratch;
    std::vector<int> near, used;
    std::vector<WarpedLayer> layers;
    std::vector<int32_t> owner;
    for (int64_t by = 0; by < layer_rect.height; by += kLabelBlock) {
      for (int64_t bx = 0; bx < layer_rect.width; bx += kLabelBlock) {
        const PixelRect block =
            PixelRect{bx, by, kLabelBlock, kLabelBlock}.Intersection(layer_rect);
        index.Query(block, &near);
        if (layers.size() < near.size()) layers.resize(near.size());
        used.clear();
        for (int image : near) {
          WarpedLayer& l = layers[used.size()];
          SOFFIT_RETURN_IF_ERROR(warp(image, scale, block, &l));
          if (l.valid_count > 0) used.push_back(image);
        }
        if (used.empty()) continue;
        std::vector<const uint8_t*> valid;
        for (size_t l = 0; l < used.size(); ++l) valid.push_back(layers[l].valid.data());
        owner.resize(static_cast<size_t>(block.pixel_count()));
        nearest.Assign(block, used, valid, &scratch, owner.data());
        for (int64_t j = 0; j < block.height; ++j) {
          for (int64_t i = 0; i < block.width; ++i) {
            const int32_t o = owner[static_cast<size_t>(j * block.width + i)];
            if (o >= 0) labels.Set(block.x + i, block.y + j, used[static_cast<size_t>(o)]);
          }
        }
      }
    }
  }

  // 2. One minimum cut per overlapping pair, in ascending order.
  WarpedLayer la, lb;
  const SeamOwner borders(&index);
  GradientScratch gradient_scratch;
  std::vector<float> grad_a, grad_b, diff, grad, margin;
  std::vector<uint8_t> kind;
  std::vector<int> node;
  std::vector<int> candidates;
  for (const Footprint& fa : index.footprints()) {
    const PixelRect box_a = CellBox(fa);
    index.Query(box_a, &candidates);
    for (int b : candidates) {
      if (b <= fa.image) continue;
      const Footprint& fb = *index.footprint(b);
      const PixelRect overlap = box_a.Intersection(CellBox(fb));
      if (overlap.empty()) continue;
      const PixelRect region = overlap.Grown(2).Intersection(layer_rect);
      if (region.empty()) continue;
      ++sum.pairs;
      const int a = fa.image;
      SOFFIT_RETURN_IF_ERROR(warp(a, scale, region, &la));
      SOFFIT_RETURN_IF_ERROR(warp(b, scale, region, &lb));
      if (la.valid_count == 0 || lb.valid_count == 0) continue;
      const int64_t w = region.width, h = region.height, n = w * h;

      // Nodes: cells labelled a or b; free where both are valid.
      kind.assign(static_cast<size_t>(n), kNone);
      int64_t free_cells = 0, sources = 0, sinks = 0;
      for (int64_t j = 0; j < h; ++j) {
        for (int64_t i = 0; i < w; ++i) {
          const size_t k = static_cast<size_t>(j * w + i);
          const int32_t label = labels.at(region.x + i, region.y + j);
          if (label != a && label != b) continue;
          const bool va = la.valid[k] != 0, vb = lb.valid[k] != 0;
          if (va && vb) {
            kind[k] = kFree;
            ++free_cells;
          } else {
            // A label is always valid where it stands; the other image is not.
            kind[k] = label == a ? kSource : kSink;
            ++(label == a ? sources : sinks);
          }
        }
      }
      if (free_cells == 0 || sources == 0 || sinks == 0) continue;
      ++sum.pairs_cut;
      sum.free_cells += free_cells;

      SOFFIT_RETURN_IF_ERROR(CellGradient(warp, a, scale, region, la, &gradient_scratch, &grad_a));
      SOFFIT_RETURN_IF_ERROR(CellGradient(warp, b, scale, region, lb, &gradient_scratch, &grad_b));
      diff.assign(static_cast<size_t>(n), 0.0f);
      grad.assign(static_cast<size_t>(n), 0.0f);
      margin.assign(static_cast<size_t>(n), 0.0f);
      double diff_mean = 0, grad_mean = 0, margin_max = 1e-6;
      for (int64_t k = 0; k < n; ++k) {
        const size_t u = static_cast<size_t>(k);
        grad[u] = std::max(grad_a[u], grad_b[u]);
        if (kind[u] != kFree) continue;
        const double x = double(region.x + k % w), y = double(region.y + k / w);
        margin[u] = static_cast<float>(
            std::min(borders.BorderDistance(a, x, y), borders.BorderDistance(b, x, y)));
        margin_max = std::max(margin_max, double(margin[u]));
        float d = 0;
        for (int c = 0; c < 3; ++c) {
          d += std::abs(std::sqrt(std::max(la.rgb[u * 3 + c], 0.0f)) -
                        std::sqrt(std::max(lb.rgb[u * 3 + c], 0.0f)));
        }
        diff[u] = d / 3;
        diff_mean += diff[u];
        grad_mean += grad[u];
      }
      diff_mean = std::max(diff_mean / double(free_cells), 1e-3);
      grad_mean = std::max(grad_mean / double(free_cells), 1e-3);

      node.assign(static_cast<size_t>(n), -1);
      cv::detail::GCGraph<int64_t> graph(static_cast<unsigned>(n), static_cast<unsigned>(4 * n));
      for (int64_t k = 0; k < n; ++k) {
        const size_t u = static_cast<size_t>(k);
        if (kind[u] == kNone) continue;
        node[u] = graph.addVtx();
        if (kind[u] == kSource) graph.addTermWeights(node[u], kInfinite, 0);
        if (kind[u] == kSink) graph.addTermWeights(node[u], 0, kInfinite);
      }
      const auto capacity = [&](size_t p, size_t q) {
        const double d = 0.5 * (diff[p] + diff[q]) / diff_mean;
        const double g = std::max(grad[p], grad[q]) / grad_mean;
        const double m = 0.5 * (margin[p] + margin[q]) / margin_max;
        const double cost = 1 + options.colour_weight * d + options.gradient_weight * g * g +
                            options.centre_weight * (1 - m);
        return std::clamp<int64_t>(std::llround(cost * kUnit), 1, kMaxCapacity);
      };
      int64_t edges = 0;
      for (int64_t j = 0; j < h; ++j) {
        for (int64_t i = 0; i < w; ++i) {
          const size_t p = static_cast<size_t>(j * w + i);
          if (kind[p] == kNone) continue;
          for (const size_t q : {p + 1, p + static_cast<size_t>(w)}) {
            if ((q == p + 1 && i + 1 >= w) || (q != p + 1 && j + 1 >= h)) continue;
            if (kind[q] == kNone || (kind[p] != kFree && kind[q] != kFree)) continue;
            const int64_t c = capacity(p, q);
            graph.addEdges(node[p], node[q], c, c);
            ++edges;
          }
        }
      }
      if (edges == 0) continue;
      graph.maxFlow();
      for (int64_t j = 0; j < h; ++j) {
        for (int64_t i = 0; i < w; ++i) {
          const size_t k = static_cast<size_t>(j * w + i);
          if (kind[k] != kFree) continue;
          const int32_t label = graph.inSourceSegment(node[k]) ? a : b;
          if (label != labels.at(region.x + i, region.y + j)) {
            labels.Set(region.x + i, region.y + j, label);
            ++sum.relabels;
          }
        }
      }
    }
  }
  sum.label_bytes = labels.bytes();
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary != nullptr) *summary = sum;
  return labels;
}

}  // namespace soffit
