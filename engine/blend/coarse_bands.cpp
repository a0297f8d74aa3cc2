#include "engine/blend/coarse_bands.h"

#include <algorithm>

#include "engine/check.h"

namespace soffit {

CoarseLayerMeans::CoarseLayerMeans(int64_t x0, int64_t y0, int64_t width, int64_t height, int level)
    : x0_(x0), y0_(y0), width_(width), height_(height), level_(level) {
  SOFFIT_CHECK(level >= 1 && level <= 16, "coarse level " << level);
  SOFFIT_CHECK(width > 0 && height > 0, "empty coarse layer");
  shape_.node_x = BoxMeanNode(x0, level);
  shape_.node_y = BoxMeanNode(y0, level);
  shape_.nodes_w = BoxMeanNode(x0 + width - 1, level) + 1 - shape_.node_x;
  shape_.nodes_h = BoxMeanNode(y0 + height - 1, level) + 1 - shape_.node_y;
  sums_.assign(static_cast<size_t>(shape_.nodes_w * shape_.nodes_h * 4), 0.0);
}

void CoarseLayerMeans::AddRow(int64_t y, const float* rgb, const uint8_t* valid) {
  SOFFIT_CHECK(y >= y0_ && y < y0_ + height_, "coarse row " << y << " outside the layer");
  double* row = sums_.data() + (BoxMeanNode(y, level_) - shape_.node_y) * shape_.nodes_w * 4;
  // Runs of pixels in one node's box, summed, then added: exact either way in double.
  for (int64_t x = 0; x < width_;) {
    const int64_t node = BoxMeanNode(x0_ + x, level_);
    const int64_t end = std::min(width_, BoxMeanFirstPixel(node + 1, level_) - x0_);
    double s[4] = {0, 0, 0, 0};
    for (; x < end; ++x) {
      if (!valid[x]) continue;
      for (int c = 0; c < 3; ++c) s[c] += rgb[3 * x + c];
      s[3] += 1;
    }
    double* n = row + (node - shape_.node_x) * 4;
    for (int c = 0; c < 4; ++c) n[c] += s[c];
  }
}

CoarseLayer CoarseLayerMeans::Finish() const {
  CoarseLayer out = shape_;
  const size_t n = static_cast<size_t>(out.nodes_w * out.nodes_h);
  out.rgb.assign(n * 3, 0.0f);
  out.coverage.assign(n, 0.0f);
  out.weight.assign(n, 0.0f);
  const double area = double(int64_t{1} << (2 * level_));
  for (size_t k = 0; k < n; ++k) {
    const double* s = sums_.data() + 4 * k;
    if (s[3] <= 0) continue;
    for (int c = 0; c < 3; ++c) out.rgb[3 * k + c] = static_cast<float>(s[c] / s[3]);
    out.coverage[k] = static_cast<float>(s[3] / area);
  }
  return out;
}

CoarseLevel BlendCoarseBands(int64_t nodes_x, int64_t nodes_y, int level, int bands,
                             const std::vector<CoarseLayer>& layers) {
  SOFFIT_CHECK(
      nodes_x > 0 && nodes_y > 0 && nodes_x < (int64_t{1} << 30) && nodes_y < (int64_t{1} << 30),
      "coarse canvas " << nodes_x << " x " << nodes_y);
  CoarseLevel out;
  out.level = level;
  out.nodes_x = nodes_x;
  out.nodes_y = nodes_y;
  const int64_t n = nodes_x * nodes_y;
  out.rgb.assign(static_cast<size_t>(n * 3), 0.0f);
  const MultiBandBlender blender(MultiBandOptions{bands});
  BlendScratch scratch;
  const int w = static_cast<int>(nodes_x), h = static_cast<int>(nodes_y);
  MultiBandBlender::Session session(blender, 0, 0, w, h, BlendRect{0, 0, w, h}, &scratch);
  std::vector<float> rgb(static_cast<size_t>(n * 3), 0.0f), weight(static_cast<size_t>(n), 0.0f);
  std::vector<uint8_t> valid(static_cast<size_t>(n), 0);
  std::vector<float> row;
  static constexpr float kTaps[5] = {1 / 16.0f, 4 / 16.0f, 6 / 16.0f, 4 / 16.0f, 1 / 16.0f};
  for (const CoarseLayer& l : layers) {
    // The layer's nodes inside the canvas, grown by the blur's reach.
    const int64_t gx0 = std::max<int64_t>(0, l.node_x - 2),
                  gy0 = std::max<int64_t>(0, l.node_y - 2);
    const int64_t gx1 = std::min(nodes_x, l.node_x + l.nodes_w + 2);
    const int64_t gy1 = std::min(nodes_y, l.node_y + l.nodes_h + 2);
    if (gx0 >= gx1 || gy0 >= gy1) continue;
    const auto indicator = [&](int64_t x, int64_t y) -> float {
      if (x < l.node_x || y < l.node_y || x >= l.node_x + l.nodes_w || y >= l.node_y + l.nodes_h) {
        return 0.0f;
      }
      return l.weight[static_cast<size_t>((y - l.node_y) * l.nodes_w + x - l.node_x)];
    };
    // Horizontal then vertical binomial pass of the indicator, into `weight`.
    const int64_t bw = gx1 - gx0;
    std::vector<float> horizontal(static_cast<size_t>(bw * (gy1 - gy0 + 4)), 0.0f);
    for (int64_t y = gy0 - 2; y < gy1 + 2; ++y) {
      for (int64_t x = gx0; x < gx1; ++x) {
        float s = 0;
        for (int t = 0; t < 5; ++t) s += kTaps[t] * indicator(x + t - 2, y);
        horizontal[static_cast<size_t>((y - gy0 + 2) * bw + x - gx0)] = s;
      }
    }
    for (int64_t y = gy0; y < gy1; ++y) {
      for (int64_t x = gx0; x < gx1; ++x) {
        float s = 0;
        for (int t = 0; t < 5; ++t) {
          s += kTaps[t] * horizontal[static_cast<size_t>((y - gy0 + t) * bw + x - gx0)];
        }
        const size_t k = static_cast<size_t>(y * nodes_x + x);
        const float c = l.coverage_at(x, y);
        valid[k] = c > 0 ? 1 : 0;
        weight[k] = s * c;
        if (c > 0) {
          const size_t j = static_cast<size_t>((y - l.node_y) * l.nodes_w + x - l.node_x);
          for (int ch = 0; ch < 3; ++ch) rgb[k * 3 + ch] = l.rgb[j * 3 + ch];
        }
      }
    }
    session.Add(BlendLayer{rgb.data(), weight.data(), valid.data()});
    // Clear what this layer set, so the next one starts from nothing.
    for (int64_t y = gy0; y < gy1; ++y) {
      std::fill_n(valid.data() + y * nodes_x + gx0, bw, uint8_t{0});
      std::fill_n(weight.data() + y * nodes_x + gx0, bw, 0.0f);
    }
  }
  session.Finish(out.rgb.data(), nullptr);
  return out;
}

void FillAloneTop(const CoarseLevel& coarse, const CoarseLayer& layer, TopExpansion* expansion) {
  SOFFIT_CHECK(expansion != nullptr, "FillAloneTop without an expansion");
  const int64_t x0 = expansion->top_x0(), y0 = expansion->top_y0();
  const int w = expansion->top_width(), h = expansion->top_height();
  float* out[3] = {expansion->top(0), expansion->top(1), expansion->top(2)};
  for (int j = 0; j < h; ++j) {
    const int64_t ny = y0 + j;
    const bool row_in = ny >= 0 && ny < coarse.nodes_y;
    const bool layer_row = ny >= layer.node_y && ny < layer.node_y + layer.nodes_h;
    for (int i = 0; i < w; ++i) {
      const int64_t nx = x0 + i;
      const bool inside = row_in && nx >= 0 && nx < coarse.nodes_x;
      const bool mine = layer_row && nx >= layer.node_x && nx < layer.node_x + layer.nodes_w;
      const size_t k = static_cast<size_t>(int64_t{j} * w + i);
      for (int c = 0; c < 3; ++c) {
        // As Session::Finish: the coarse result (0 off the canvas) less the box mean (0
        // where the layer has no valid pixel: CoarseLayerMeans::Finish leaves those at 0).
        const float top =
            inside ? coarse.rgb[static_cast<size_t>((ny * coarse.nodes_x + nx) * 3 + c)] : 0.0f;
        const float mean =
            mine ? layer.rgb[static_cast<size_t>(
                       ((ny - layer.node_y) * layer.nodes_w + nx - layer.node_x) * 3 + c)]
                 : 0.0f;
        out[c][k] = top - mean;
      }
    }
  }
}

}  // namespace soffit
