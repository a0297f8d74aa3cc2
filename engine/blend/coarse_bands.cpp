#include "engine/blend/coarse_bands.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstring>

#include "engine/check.h"

namespace soffit {

CoarseLayer CoarseLayerShape(int64_t x0, int64_t y0, int64_t width, int64_t height, int level) {
  CoarseLayer shape;
  shape.node_x = BoxMeanNode(x0, level);
  shape.node_y = BoxMeanNode(y0, level);
  shape.nodes_w = BoxMeanNode(x0 + width - 1, level) + 1 - shape.node_x;
  shape.nodes_h = BoxMeanNode(y0 + height - 1, level) + 1 - shape.node_y;
  return shape;
}

CoarseLayerMeans::CoarseLayerMeans(int64_t x0, int64_t y0, int64_t width, int64_t height, int level)
    : x0_(x0), y0_(y0), width_(width), height_(height), level_(level) {
  SOFFIT_CHECK(level >= 1 && level <= 16, "coarse level " << level);
  SOFFIT_CHECK(width > 0 && height > 0, "empty coarse layer");
  shape_ = CoarseLayerShape(x0, y0, width, height, level);
  sums_.assign(static_cast<size_t>(shape_.nodes_w * shape_.nodes_h * 4), 0.0);
}

template <typename Run>
void CoarseLayerMeans::ForNodeRuns(int64_t node_row, Run&& run) {
  double* row = sums_.data() + (node_row - shape_.node_y) * shape_.nodes_w * 4;
  for (int64_t x = 0; x < width_;) {
    const int64_t node = BoxMeanNode(x0_ + x, level_);
    const int64_t end = std::min(width_, BoxMeanFirstPixel(node + 1, level_) - x0_);
    run(x, end, row + (node - shape_.node_x) * 4);
    x = end;
  }
}

void CoarseLayerMeans::AddRow(int64_t y, const float* rgb, const uint8_t* valid) {
  SOFFIT_CHECK(y >= y0_ && y < y0_ + height_, "coarse row " << y << " outside the layer");
  SOFFIT_CHECK(sample_scale_ <= 0, "coarse means: AddRow after AddSamples");
  sample_scale_ = 0;
  // Runs of pixels in one node's box, summed, then added. A run's sum is exact in any order:
  // a colour is 0 or a float of at least 2^-16 (1/65535), so a multiple of 2^-39, and a run of
  // at most 2^14 of them (any level soffit plans: F = 4 at 10^9 pixels) sums under 2^14, which
  // 53 bits hold. So a pixel's colour and count are added as one vector of 4 doubles, the
  // even and odd pixels into two sums the processor runs side by side (this loop was 8% of a
  // blend's CPU, waiting on one chain of scalar additions), an invalid pixel adding 0 (its
  // colour, always finite, times 0) instead of branching.
  using F4 = float __attribute__((vector_size(16)));
  using D4 = double __attribute__((vector_size(32)));
  // Pixel i's colour and 1; reads 4 floats, so only for pixels before the row's last.
  const auto pixel = [rgb](int64_t i) {
    F4 f;
    std::memcpy(&f, rgb + 3 * i, sizeof(f));
    D4 d = __builtin_convertvector(f, D4);
    d[3] = 1.0;
    return d;
  };
  ForNodeRuns(BoxMeanNode(y, level_), [&](int64_t x, int64_t end, double* n) {
    const int64_t vector_end = std::min(end, width_ - 1);
    D4 even = {0, 0, 0, 0}, odd = {0, 0, 0, 0};
    for (; x + 1 < vector_end; x += 2) {
      even += pixel(x) * (valid[x] != 0 ? 1.0 : 0.0);
      odd += pixel(x + 1) * (valid[x + 1] != 0 ? 1.0 : 0.0);
    }
    for (; x < end; ++x) {
      if (!valid[x]) continue;
      for (int c = 0; c < 3; ++c) even[c] += rgb[3 * x + c];
      even[3] += 1;
    }
    D4 sum;
    std::memcpy(&sum, n, sizeof(sum));
    sum += even + odd;
    std::memcpy(n, &sum, sizeof(sum));
  });
}

template <typename In, int kChannels>
void CoarseLayerMeans::AddSampleRow(int64_t y, const In* px) {
  constexpr In kHalf = sizeof(In) == 1 ? 128 : 32768;
  constexpr int kG = kChannels == 2 ? 0 : 1, kB = kChannels == 2 ? 0 : 2;
  // A node's run holds at most 2^16 pixels (level <= 16), so its sums fit 32 bits even for
  // 16-bit samples; they are exact in the doubles across rows (below 2^53).
  ForNodeRuns(BoxMeanNode(y, level_), [&](int64_t x, int64_t end, double* s) {
    uint32_t r = 0, g = 0, b = 0, n = 0;
    for (; x < end; ++x) {
      const In* p = px + x * kChannels;
      const uint32_t v = p[kChannels - 1] >= kHalf ? 1 : 0;
      r += v * p[0];
      g += v * p[kG];
      b += v * p[kB];
      n += v;
    }
    s[0] += r;
    s[1] += g;
    s[2] += b;
    s[3] += n;
  });
}

void CoarseLayerMeans::AddRgba8Row(int64_t y, const uint8_t* px) {
  // Column sums first, eight pixels at a time (a pixel's 4 bytes as one 32-bit lane: valid
  // where the alpha byte's top bit is set, alpha >= 128), reduced into the nodes once per node
  // row (FlushColumns) instead of once per row: the reductions across lanes cost more than
  // the sums. At most 2^16 rows of a node row, so a column's sums fit 32 bits.
  const int64_t node_row = BoxMeanNode(y, level_);
  if (node_row != columns_row_) FlushColumns();
  columns_row_ = node_row;
  columns_held_ = true;
  if (columns_.empty()) columns_.assign(static_cast<size_t>(width_ * 4), 0);
  uint32_t* cr = columns_.data();
  uint32_t* cg = cr + width_;
  uint32_t* cb = cg + width_;
  uint32_t* cn = cb + width_;
  using U8 = uint32_t __attribute__((vector_size(32)));
  int64_t x = 0;
  for (; x + 8 <= width_; x += 8) {
    U8 p, r, g, b, n;
    std::memcpy(&p, px + x * 4, sizeof(p));
    const U8 valid = p >> 31;
    const U8 masked = p & (U8{} - valid);
    std::memcpy(&r, cr + x, sizeof(r));
    std::memcpy(&g, cg + x, sizeof(g));
    std::memcpy(&b, cb + x, sizeof(b));
    std::memcpy(&n, cn + x, sizeof(n));
    r += masked & 0xff;
    g += (masked >> 8) & 0xff;
    b += (masked >> 16) & 0xff;
    n += valid;
    std::memcpy(cr + x, &r, sizeof(r));
    std::memcpy(cg + x, &g, sizeof(g));
    std::memcpy(cb + x, &b, sizeof(b));
    std::memcpy(cn + x, &n, sizeof(n));
  }
  for (; x < width_; ++x) {
    const uint8_t* p = px + x * 4;
    const uint32_t v = p[3] >= 128 ? 1 : 0;
    cr[x] += v * p[0];
    cg[x] += v * p[1];
    cb[x] += v * p[2];
    cn[x] += v;
  }
}

void CoarseLayerMeans::FlushColumns() {
  if (!columns_held_) return;
  columns_held_ = false;
  const uint32_t* planes[4] = {columns_.data(), columns_.data() + width_,
                               columns_.data() + 2 * width_, columns_.data() + 3 * width_};
  ForNodeRuns(columns_row_, [&](int64_t x, int64_t end, double* s) {
    for (int c = 0; c < 4; ++c) {
      uint32_t sum = 0;  // at most 2^16 x 2^16 pixels of 255: fits (level <= 16, below 2^32)
      for (int64_t i = x; i < end; ++i) sum += planes[c][i];
      s[c] += sum;
    }
  });
  std::fill(columns_.begin(), columns_.end(), 0u);
}

void CoarseLayerMeans::AddSamples(int64_t y, const uint8_t* samples, bool sixteen, int channels) {
  SOFFIT_CHECK(y >= y0_ && y < y0_ + height_, "coarse row " << y << " outside the layer");
  SOFFIT_CHECK(channels == 2 || channels == 4, "coarse means: " << channels << " channels");
  const double scale = sixteen ? 1.0 / 65535.0 : 1.0 / 255.0;
  SOFFIT_CHECK(sample_scale_ < 0 || sample_scale_ == scale,
               "coarse means: AddSamples after AddRow, or of another sample size");
  sample_scale_ = scale;
  if (sixteen) {
    const auto* px = reinterpret_cast<const uint16_t*>(samples);
    if (channels == 4) {
      AddSampleRow<uint16_t, 4>(y, px);
    } else {
      AddSampleRow<uint16_t, 2>(y, px);
    }
  } else if (channels == 4) {
    AddRgba8Row(y, samples);
  } else {
    AddSampleRow<uint8_t, 2>(y, samples);
  }
}

CoarseLayer CoarseLayerMeans::Finish() {
  FlushColumns();
  std::vector<uint32_t>().swap(columns_);
  CoarseLayer out = shape_;
  const size_t n = static_cast<size_t>(out.nodes_w * out.nodes_h);
  out.rgb.assign(n * 3, 0.0f);
  out.coverage.assign(n, 0.0f);
  out.weight.assign(n, 0.0f);
  const double area = double(int64_t{1} << (2 * level_));
  for (size_t k = 0; k < n; ++k) {
    const double* s = sums_.data() + 4 * k;
    if (s[3] <= 0) continue;
    // Summed samples are scaled once, here; summed floats are already in [0, 1].
    for (int c = 0; c < 3; ++c) {
      out.rgb[3 * k + c] =
          static_cast<float>(sample_scale_ > 0 ? s[c] / s[3] * sample_scale_ : s[c] / s[3]);
    }
    out.coverage[k] = static_cast<float>(s[3] / area);
  }
  return out;
}

namespace {

// The layers' composite at the nodes: the mean of the box means of the layers with weight
// there, by weight (the owner's means where the weights are a partition); `has` marks the
// nodes that have one.
void Composite(int64_t nodes_x, int64_t nodes_y, const std::vector<CoarseLayer>& layers,
               std::vector<float>* rgb, std::vector<uint8_t>* has) {
  const int64_t n = nodes_x * nodes_y;
  rgb->resize(static_cast<size_t>(n * 3));
  has->resize(static_cast<size_t>(n));
  // Row by row on all threads, each node's layers in their order (the sums' order, so the
  // same bits on any number of threads); one row of weight sums per row.
  const auto rows_of = [&](const tbb::blocked_range<int64_t>& rows) {
    std::vector<float> total(static_cast<size_t>(nodes_x));
    for (int64_t y = rows.begin(); y < rows.end(); ++y) {
      float* out = rgb->data() + y * nodes_x * 3;
      std::fill_n(out, nodes_x * 3, 0.0f);
      std::fill(total.begin(), total.end(), 0.0f);
      for (const CoarseLayer& l : layers) {
        const int64_t j = y - l.node_y;
        if (j < 0 || j >= l.nodes_h) continue;
        for (int64_t i = std::max<int64_t>(0, -l.node_x);
             i < std::min(l.nodes_w, nodes_x - l.node_x); ++i) {
          const size_t src = static_cast<size_t>(j * l.nodes_w + i);
          if (l.coverage[src] <= 0) continue;
          const float w = l.weight[src];
          if (w <= 0) continue;
          const int64_t x = l.node_x + i;
          for (int c = 0; c < 3; ++c) out[x * 3 + c] += w * l.rgb[src * 3 + c];
          total[static_cast<size_t>(x)] += w;
        }
      }
      uint8_t* flags = has->data() + y * nodes_x;
      for (int64_t x = 0; x < nodes_x; ++x) {
        const float t = total[static_cast<size_t>(x)];
        flags[x] = t > 0 ? 1 : 0;
        if (t <= 0) continue;
        for (int c = 0; c < 3; ++c) out[x * 3 + c] /= t;
      }
    }
  };
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, nodes_y, 16), rows_of);
}

// Nodes [x0, x1) x [y0, y1) of the node canvas.
struct Box {
  int64_t x0, y0, x1, y1;
};

// A layer's extension past its data (coarse_bands.h): the composite times the layer's ratio
// to it, the ratio carried outwards ring by ring from the data's edge, each node of a ring
// the mean of its 4-neighbours in the rings before it. The composite is held for the whole
// canvas; the layer's arrays, its ratios and ring states over its box only, with a border of
// walls so the rings need no bounds checks (CoarseStageBytes). Prepare once; then
// Apply is const, the per-layer state in the caller's Rings.
class Extension {
 public:
  struct Node {
    int64_t local, global;
  };
  // One layer's ratios, ring states and rings (reused from layer to layer).
  struct Rings {
    std::vector<float> ratio;
    std::vector<uint8_t> state;
    std::vector<Node> ring, next;
  };

  void Prepare(int64_t nodes_x, int64_t nodes_y, const std::vector<CoarseLayer>& layers) {
    nodes_x_ = nodes_x;
    Composite(nodes_x, nodes_y, layers, &composite_, &has_);
  }

  // The composite's colour array (3 floats per node of the canvas), given up once every
  // layer is extended: the coarse result reuses it.
  std::vector<float> TakeComposite() {
    std::vector<uint8_t>().swap(has_);
    return std::move(composite_);
  }

  // Extends the layer whose colour and data are in `colour` and `data` over `box` by `reach`
  // rings, wherever the composite has a colour. Both arrays are box-local with a wall all
  // round (CoarseSlot's layout): (bw + 2) x (bh + 2) nodes, colour 3 floats per node.
  void Apply(const Box& box, int reach, float* colour, uint8_t* data, Rings* rings) const {
    std::vector<float>& ratio = rings->ratio;
    std::vector<uint8_t>& state = rings->state;
    std::vector<Node>& ring = rings->ring;
    std::vector<Node>& next = rings->next;
    // Box-local nodes, row-major with a wall all round: local (i + 1, j + 1) is node
    // (box.x0 + i, box.y0 + j).
    const int64_t bw = box.x1 - box.x0, bh = box.y1 - box.y0, stride = bw + 2;
    state.assign(static_cast<size_t>(stride * (bh + 2)), kWall);
    ratio.resize(state.size() * 3);
    const int64_t local_step[4] = {-1, 1, -stride, stride};
    const int64_t global_step[4] = {-1, 1, -nodes_x_, nodes_x_};
    // Ratios of colours in [0, 1] with this added to both sides: dark nodes, whose ratio
    // would be noise, continue the layer's offset instead.
    constexpr float kFloor = 1.0f / 255.0f;
    ring.clear();
    for (int64_t j = 0; j < bh; ++j) {
      const int64_t row = (box.y0 + j) * nodes_x_ + box.x0;
      for (int64_t i = 0; i < bw; ++i) {
        const int64_t k = row + i, local = (j + 1) * stride + i + 1;
        if (!data[local]) {
          state[static_cast<size_t>(local)] = kOpen;
          continue;
        }
        state[static_cast<size_t>(local)] = kDone;
        float* r = ratio.data() + local * 3;
        if (!has_[static_cast<size_t>(k)]) {
          // No composite to compare with (the caller's weights leave the node out).
          r[0] = r[1] = r[2] = 1.0f;
          continue;
        }
        for (int c = 0; c < 3; ++c) {
          r[c] = (colour[local * 3 + c] + kFloor) / (composite_[k * 3 + c] + kFloor);
        }
        ring.push_back({local, k});
      }
    }
    for (int step = 0; step < reach && !ring.empty(); ++step) {
      next.clear();
      for (const Node& n : ring) {
        for (int d = 0; d < 4; ++d) {
          uint8_t& st = state[static_cast<size_t>(n.local + local_step[d])];
          if (st != kOpen) continue;
          st = kNext;
          next.push_back({n.local + local_step[d], n.global + global_step[d]});
        }
      }
      // The new ring's ratios from the rings before it only.
      for (const Node& n : next) {
        float sum[3] = {0, 0, 0};
        int count = 0;
        for (int d = 0; d < 4; ++d) {
          const int64_t m = n.local + local_step[d];
          if (state[static_cast<size_t>(m)] != kDone) continue;
          for (int c = 0; c < 3; ++c) sum[c] += ratio[static_cast<size_t>(m * 3 + c)];
          ++count;
        }
        for (int c = 0; c < 3; ++c) ratio[static_cast<size_t>(n.local * 3 + c)] = sum[c] / count;
      }
      for (const Node& n : next) {
        state[static_cast<size_t>(n.local)] = kDone;
        const size_t k = static_cast<size_t>(n.global);
        if (!has_[k]) continue;
        data[n.local] = 1;
        for (int c = 0; c < 3; ++c) {
          colour[n.local * 3 + c] = std::max(
              0.0f, (composite_[k * 3 + c] + kFloor) * ratio[static_cast<size_t>(n.local * 3 + c)] -
                        kFloor);
        }
      }
      ring.swap(next);
    }
  }

 private:
  static constexpr uint8_t kOpen = 0, kNext = 1, kDone = 2, kWall = 3;

  int64_t nodes_x_ = 0;
  std::vector<float> composite_;
  std::vector<uint8_t> has_;
};

// The layer's nodes inside the canvas, grown by the blur's reach or the extension: all a
// layer's arrays and pyramid cover in the coarse stage.
Box GrownBox(const CoarseLayer& l, int64_t nodes_x, int64_t nodes_y, int extension) {
  const int64_t grow = std::max(2, extension);
  return Box{std::max<int64_t>(0, l.node_x - grow), std::max<int64_t>(0, l.node_y - grow),
             std::min(nodes_x, l.node_x + l.nodes_w + grow),
             std::min(nodes_y, l.node_y + l.nodes_h + grow)};
}

// One layer's input to the coarse session, over its grown box with a wall of one node all
// round (the Extension's layout): colour (3 floats per node; read only where valid), weight
// and validity, and the view the session takes of them. Reused from layer to layer.
struct CoarseSlot {
  std::vector<float> rgb, weight, horizontal;
  std::vector<uint8_t> valid;
  Extension::Rings rings;
  BlendLayer view;
};

// Fills `slot` for layer `l`: the caller's seam indicator smoothed by one binomial pass times
// the valid fraction, the box means, and the extension. Reentrant (the slot is the caller's).
void PrepareLayer(const CoarseLayer& l, int64_t nodes_x, int64_t nodes_y, int extension,
                  const Extension& extend, CoarseSlot* slot) {
  static constexpr float kTaps[5] = {1 / 16.0f, 4 / 16.0f, 6 / 16.0f, 4 / 16.0f, 1 / 16.0f};
  const Box grown = GrownBox(l, nodes_x, nodes_y, extension);
  const int64_t gx0 = grown.x0, gy0 = grown.y0, gx1 = grown.x1, gy1 = grown.y1;
  const int64_t bw = gx1 - gx0, bh = gy1 - gy0, stride = bw + 2;
  const size_t cells = static_cast<size_t>(stride * (bh + 2));
  std::vector<float>& rgb = slot->rgb;
  std::vector<float>& weight = slot->weight;
  std::vector<uint8_t>& valid = slot->valid;
  rgb.resize(cells * 3);
  weight.assign(cells, 0.0f);
  valid.assign(cells, 0);
  const auto local = [&](int64_t x, int64_t y) {
    return static_cast<size_t>((y - gy0 + 1) * stride + x - gx0 + 1);
  };
  const auto indicator = [&](int64_t x, int64_t y) -> float {
    if (x < l.node_x || y < l.node_y || x >= l.node_x + l.nodes_w || y >= l.node_y + l.nodes_h) {
      return 0.0f;
    }
    return l.weight[static_cast<size_t>((y - l.node_y) * l.nodes_w + x - l.node_x)];
  };
  // Horizontal then vertical binomial pass of the indicator, into `weight`, over the layer's
  // nodes grown by the blur's reach (inside the grown box: it grows by at least 2).
  const int64_t wx0 = std::max<int64_t>(0, l.node_x - 2), wy0 = std::max<int64_t>(0, l.node_y - 2);
  const int64_t wx1 = std::min(nodes_x, l.node_x + l.nodes_w + 2);
  const int64_t wy1 = std::min(nodes_y, l.node_y + l.nodes_h + 2);
  const int64_t ww = wx1 - wx0;
  std::vector<float>& horizontal = slot->horizontal;
  horizontal.assign(static_cast<size_t>(ww * (wy1 - wy0 + 4)), 0.0f);
  for (int64_t y = wy0 - 2; y < wy1 + 2; ++y) {
    for (int64_t x = wx0; x < wx1; ++x) {
      float s = 0;
      for (int t = 0; t < 5; ++t) s += kTaps[t] * indicator(x + t - 2, y);
      horizontal[static_cast<size_t>((y - wy0 + 2) * ww + x - wx0)] = s;
    }
  }
  for (int64_t y = wy0; y < wy1; ++y) {
    for (int64_t x = wx0; x < wx1; ++x) {
      float s = 0;
      for (int t = 0; t < 5; ++t) {
        s += kTaps[t] * horizontal[static_cast<size_t>((y - wy0 + t) * ww + x - wx0)];
      }
      const size_t k = local(x, y);
      const float c = l.coverage_at(x, y);
      valid[k] = c > 0 ? 1 : 0;
      weight[k] = s * c;
      if (c > 0) {
        const size_t j = static_cast<size_t>((y - l.node_y) * l.nodes_w + x - l.node_x);
        for (int ch = 0; ch < 3; ++ch) rgb[k * 3 + ch] = l.rgb[j * 3 + ch];
      }
    }
  }
  if (extension > 0) extend.Apply(grown, extension, rgb.data(), valid.data(), &slot->rings);
  BlendLayer& in = slot->view;
  in = BlendLayer{rgb.data() + local(gx0, gy0) * 3, weight.data() + local(gx0, gy0),
                  valid.data() + local(gx0, gy0)};
  in.stride = stride;
  in.rect_x = static_cast<int>(gx0);
  in.rect_y = static_cast<int>(gy0);
  in.rect_w = static_cast<int>(bw);
  in.rect_h = static_cast<int>(bh);
}
}  // namespace

int CoarseExtensionNodes(int bands) {
  return bands <= 0 ? 0 : 1 << std::min(bands, kMaxCoarseExtensionLog2);
}

int64_t CoarseStageBytes(int64_t canvas_w, int64_t canvas_h, int level, int bands,
                         const std::vector<std::array<int64_t, 4>>& rects) {
  const int64_t nodes_x = CoarseNodes(canvas_w, level), nodes_y = CoarseNodes(canvas_h, level);
  const int extension = CoarseExtensionNodes(bands);
  // The largest grown box, from the nodes each rectangle's box means cover (CoarseLayerMeans).
  int64_t box_w = 1, box_h = 1;
  for (const auto& r : rects) {
    const Box g = GrownBox(CoarseLayerShape(r[0], r[1], r[2], r[3], level), nodes_x, nodes_y,
                           extension);
    box_w = std::max(box_w, g.x1 - g.x0);
    box_h = std::max(box_h, g.y1 - g.y0);
  }
  const int64_t canvas = nodes_x * nodes_y, box = (box_w + 2) * (box_h + 2);
  // The composite (12 bytes per node), which becomes the result, and its flags (1), with a
  // row of weight sums per thread while it is made; for each of the two layers prepared at
  // once, its colour, weight and validity over its walled box (17), the extension's ratios
  // and states there (13), the blur's rows (4) and the rings (two lists of 16-byte nodes, at
  // most the box's perimeter each); the session's scratch with one layer's pyramid over its
  // box.
  const int64_t threads = std::max(1, tbb::this_task_arena::max_concurrency());
  return canvas * (12 + (extension > 0 ? 1 : 0)) + threads * nodes_x * 4 +
         2 * (box * (17 + 13 + 4) + 2 * 16 * 2 * (box_w + box_h + 4)) +
         MultiBandBlender::ScratchBytes(static_cast<int>(nodes_x), static_cast<int>(nodes_y),
                                        static_cast<int>(nodes_x), static_cast<int>(nodes_y), bands,
                                        static_cast<int>(box_w), static_cast<int>(box_h));
}

CoarseLevel BlendCoarseBands(int64_t nodes_x, int64_t nodes_y, int level, int bands,
                             const std::vector<CoarseLayer>& layers, int extension) {
  SOFFIT_CHECK(
      nodes_x > 0 && nodes_y > 0 && nodes_x < (int64_t{1} << 30) && nodes_y < (int64_t{1} << 30),
      "coarse canvas " << nodes_x << " x " << nodes_y);
  SOFFIT_CHECK(extension >= 0, "coarse extension " << extension);
  CoarseLevel out;
  out.level = level;
  out.nodes_x = nodes_x;
  out.nodes_y = nodes_y;
  const int64_t n = nodes_x * nodes_y;
  const MultiBandBlender blender(MultiBandOptions{bands});
  BlendScratch scratch;
  const int w = static_cast<int>(nodes_x), h = static_cast<int>(nodes_y);
  // The session holds one layer's pyramid over that layer's grown box only.
  int max_w = 1, max_h = 1;
  std::vector<size_t> order;  // the layers with nodes on the canvas
  for (size_t i = 0; i < layers.size(); ++i) {
    const Box g = GrownBox(layers[i], nodes_x, nodes_y, extension);
    if (g.x0 >= g.x1 || g.y0 >= g.y1) continue;  // off the canvas: nothing to add
    order.push_back(i);
    max_w = std::max<int>(max_w, static_cast<int>(g.x1 - g.x0));
    max_h = std::max<int>(max_h, static_cast<int>(g.y1 - g.y0));
  }
  MultiBandBlender::Session session(blender, 0, 0, w, h, BlendRect{0, 0, w, h}, &scratch,
                                    nullptr, max_w, max_h);
  Extension extend;
  if (extension > 0) extend.Prepare(nodes_x, nodes_y, layers);
  // The layers are prepared two at a time on the threads while the session adds them one by
  // one, in their order (the sums' order: the same bits on any number of threads). Two slots
  // suffice: with two tokens in flight, layer k enters only once layer k - 2 has been added.
  constexpr size_t kSlots = 2;
  CoarseSlot slots[kSlots];
  size_t next = 0;
  const auto pick = [&](tbb::flow_control& fc) -> size_t {
    if (next == order.size()) fc.stop();
    return next == order.size() ? 0 : next++;
  };
  const auto prepare = [&](size_t k) {
    PrepareLayer(layers[order[k]], nodes_x, nodes_y, extension, extend, &slots[k % kSlots]);
    return k;
  };
  const auto add = [&](size_t k) { session.Add(slots[k % kSlots].view); };
  tbb::parallel_pipeline(
      kSlots, tbb::make_filter<void, size_t>(tbb::filter_mode::serial_in_order, pick) &
                  tbb::make_filter<size_t, size_t>(tbb::filter_mode::parallel, prepare) &
                  tbb::make_filter<size_t, void>(tbb::filter_mode::serial_in_order, add));
  for (CoarseSlot& slot : slots) slot = CoarseSlot{};
  // The result goes where the composite was: the extension needs it no more.
  if (extension > 0) out.rgb = extend.TakeComposite();
  out.rgb.resize(static_cast<size_t>(n * 3));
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
