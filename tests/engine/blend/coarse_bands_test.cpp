// Two-stage blending: the coarse bands blended once at level F (coarse_bands.h), the fine
// ones per tile onto them (MultiBandBlender::Session with a CoarseTop). A single layer comes
// back unchanged; tiles agree whatever their size; more bands in the coarse stage spread an
// exposure step further than the tiles' bands alone; identical layers give the surface back,
// the extension reaching as far as the coarsest weights;
// AddAlone gives what Add gives; box means are exact, wherever the layer sits on the node grid.
#include "engine/blend/coarse_bands.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace soffit {
namespace {

constexpr int kW = 768, kH = 512;

float Texture(int x, int y, int c, float gain) {
  uint32_t h = static_cast<uint32_t>(x) * 73856093u ^ static_cast<uint32_t>(y) * 19349663u ^
               static_cast<uint32_t>(c) * 83492791u;
  h = (h ^ (h >> 13)) * 0x5bd1e995u;
  const float noise = ((h >> 8) & 0xFF) / 255.0f - 0.5f;
  return gain * (0.4f + 0.1f * std::sin(0.03f * x + c) * std::cos(0.02f * y) + 0.1f * noise);
}

struct Layer {
  std::vector<float> rgb = std::vector<float>(size_t(kW) * kH * 3, 0.0f);
  std::vector<float> weight = std::vector<float>(size_t(kW) * kH, 0.0f);
  std::vector<uint8_t> valid = std::vector<uint8_t>(size_t(kW) * kH, 0);
  BlendLayer view() const { return {rgb.data(), weight.data(), valid.data()}; }
};

// Layer k covers columns [x0, x1) with gain `gain`, owns [own0, own1).
Layer MakeLayer(int x0, int x1, int own0, int own1, float gain) {
  Layer l;
  for (int y = 0; y < kH; ++y) {
    for (int x = x0; x < x1; ++x) {
      const size_t i = size_t(y) * kW + x;
      l.valid[i] = 1;
      for (int c = 0; c < 3; ++c) l.rgb[i * 3 + c] = Texture(x, y, c, gain);
      l.weight[i] = x >= own0 && x < own1 ? 1.0f : 0.0f;
    }
  }
  return l;
}

// The coarse stage over the whole canvas: box means, owners at the nodes from the layers'
// weights at the node's pixel.
CoarseLevel Coarse(const std::vector<Layer>& layers, int level, int bands,
                   std::vector<CoarseLayer>* means = nullptr, int extension = -1) {
  std::vector<CoarseLayer> coarse;
  for (const Layer& l : layers) {
    CoarseLayerMeans means(0, 0, kW, kH, level);
    for (int y = 0; y < kH; ++y) {
      means.AddRow(y, l.rgb.data() + size_t(y) * kW * 3, l.valid.data() + size_t(y) * kW);
    }
    CoarseLayer c = means.Finish();
    for (int64_t j = 0; j < c.nodes_h; ++j) {
      for (int64_t i = 0; i < c.nodes_w; ++i) {
        const int64_t x = std::min<int64_t>(kW - 1, (c.node_x + i) << level);
        const int64_t y = std::min<int64_t>(kH - 1, (c.node_y + j) << level);
        c.weight[size_t(j * c.nodes_w + i)] = l.weight[size_t(y * kW + x)];
      }
    }
    coarse.push_back(std::move(c));
  }
  CoarseLevel out =
      BlendCoarseBands(CoarseNodes(kW, level), CoarseNodes(kH, level), level, bands, coarse,
                       extension >= 0 ? extension : CoarseExtensionNodes(bands));
  if (means != nullptr) *means = std::move(coarse);
  return out;
}

// The canvas in tiles of `tile` (a multiple of 2^fine) with the aligned halo, two stages.
std::vector<float> Tiles(const std::vector<Layer>& layers, int fine, const CoarseLevel& coarse,
                         int tile, bool alone = false,
                         const std::vector<CoarseLayer>* means = nullptr) {
  const MultiBandBlender blender(MultiBandOptions{fine});
  const CoarseTop top = coarse.top();
  const int halo = BlendHaloAligned(fine);
  std::vector<float> out(size_t(kW) * kH * 3, 0.0f);
  BlendScratch scratch;
  for (int ty = 0; ty < kH; ty += tile) {
    for (int tx = 0; tx < kW; tx += tile) {
      const int x0 = std::max(0, tx - halo), y0 = std::max(0, ty - halo);
      const int x1 = std::min(kW, tx + tile + halo), y1 = std::min(kH, ty + tile + halo);
      const int tw = std::min(tile, kW - tx), th = std::min(tile, kH - ty);
      // Region-local copies of the layers.
      std::vector<Layer> local(layers.size());
      std::vector<std::vector<float>> rgb(layers.size()), weight(layers.size());
      std::vector<std::vector<uint8_t>> valid(layers.size());
      MultiBandBlender::Session session(blender, x0, y0, x1 - x0, y1 - y0,
                                        BlendRect{tx - x0, ty - y0, tw, th}, &scratch, &top);
      for (size_t k = 0; k < layers.size(); ++k) {
        for (int y = y0; y < y1; ++y) {
          const size_t row = size_t(y) * kW;
          rgb[k].insert(rgb[k].end(), layers[k].rgb.begin() + (row + x0) * 3,
                        layers[k].rgb.begin() + (row + x1) * 3);
          weight[k].insert(weight[k].end(), layers[k].weight.begin() + row + x0,
                           layers[k].weight.begin() + row + x1);
          valid[k].insert(valid[k].end(), layers[k].valid.begin() + row + x0,
                          layers[k].valid.begin() + row + x1);
        }
        BlendLayer view{rgb[k].data(), weight[k].data(), valid[k].data()};
        if (means != nullptr) UseBoxMeans((*means)[k], &view);
        if (alone) {
          session.AddAlone(view);
        } else {
          session.Add(view);
        }
      }
      session.Finish(out.data() + (size_t(ty) * kW + tx) * 3, nullptr, int64_t{kW} * 3);
    }
  }
  return out;
}

float MaxDifference(const std::vector<float>& a, const std::vector<float>& b) {
  float d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::fabs(a[i] - b[i]));
  return d;
}

TEST(CoarseBandsTest, BoxMeanNodesPartitionTheAxis) {
  for (int level : {1, 3, 4}) {
    for (int64_t p = -40; p < 200; ++p) {
      const int64_t n = BoxMeanNode(p, level);
      ASSERT_LE(BoxMeanFirstPixel(n, level), p);
      ASSERT_GT(BoxMeanFirstPixel(n + 1, level), p);
    }
  }
  EXPECT_EQ(CoarseNodes(768, 4), 49);  // node 48 sits at pixel 768 and its box starts at 760
}

TEST(CoarseBandsTest, ASingleLayerComesBackUnchanged) {
  // Covering part of the canvas, so the box means at its edge are partial.
  std::vector<Layer> layers = {MakeLayer(37, 700, 37, 700, 1.0f)};
  const CoarseLevel coarse = Coarse(layers, 3, 5);
  const std::vector<float> out = Tiles(layers, 3, coarse, 256);
  EXPECT_LT(MaxDifference(out, layers[0].rgb), 1e-5f);
}

TEST(CoarseBandsTest, TilesAgreeWhateverTheirSize) {
  std::vector<Layer> layers = {MakeLayer(0, 480, 0, 400, 1.0f), MakeLayer(320, kW, 400, kW, 0.8f)};
  const CoarseLevel coarse = Coarse(layers, 3, 5);
  const std::vector<float> whole = Tiles(layers, 3, coarse, 1024);
  const std::vector<float> small = Tiles(layers, 3, coarse, 64);
  const std::vector<float> mid = Tiles(layers, 3, coarse, 192);
  EXPECT_LT(MaxDifference(whole, small), 1e-5f);
  EXPECT_LT(MaxDifference(whole, mid), 1e-5f);
}

TEST(CoarseBandsTest, CoarseBandsSpreadAnExposureStepFurther) {
  // Gain 1 and 0.8 meeting at x = 400: the result's column means over the texture's (gain 1)
  // go from 1 to 0.8; the largest change between neighbouring columns is how sharp the
  // exposure step still is, with the tiles' 3 bands alone and with 5 more coarse ones.
  std::vector<Layer> layers = {MakeLayer(0, kW, 0, 400, 1.0f), MakeLayer(0, kW, 400, kW, 0.8f)};
  std::vector<double> texture(kW, 0.0);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) texture[x] += Texture(x, y, 1, 1.0f);
  }
  const auto sharpest = [&](const std::vector<float>& out) {
    std::vector<double> ratio(kW, 0.0);
    for (int x = 0; x < kW; ++x) {
      double s = 0;
      for (int y = 0; y < kH; ++y) s += out[(size_t(y) * kW + x) * 3 + 1];
      ratio[x] = s / texture[x];
    }
    double step = 0;
    for (int x = 1; x < kW; ++x) step = std::max(step, std::fabs(ratio[x] - ratio[x - 1]));
    return step;
  };
  std::vector<float> three(size_t(kW) * kH * 3);
  MultiBandBlender(MultiBandOptions{3})
      .Blend(0, 0, kW, kH, {layers[0].view(), layers[1].view()}, three.data(), nullptr);
  const std::vector<float> eight = Tiles(layers, 3, Coarse(layers, 3, 5), 256);
  std::printf("sharpest exposure step per column: 3 bands %.5f, 3 + 5 coarse bands %.5f\n",
              sharpest(three), sharpest(eight));
  EXPECT_LT(sharpest(eight), 0.25 * sharpest(three));
}

// Three crops of one surface at one exposure, each meeting the next over 100 columns.
std::vector<Layer> ThreeCrops() {
  return {MakeLayer(0, 330, 0, 280, 1.0f), MakeLayer(230, 560, 280, 500, 1.0f),
          MakeLayer(450, kW, 500, kW, 1.0f)};
}

// The surface they were cut from, over the whole canvas.
std::vector<float> TheSurface() {
  std::vector<float> surface(size_t(kW) * kH * 3);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      for (int c = 0; c < 3; ++c) surface[(size_t(y) * kW + x) * 3 + c] = Texture(x, y, c, 1.0f);
    }
  }
  return surface;
}

TEST(CoarseBandsTest, IdenticalLayersGiveTheSurfaceBack) {
  // Three crops of one surface at one exposure, each meeting the next over 100 columns. The
  // coarse bands' weights reach past the crops' edges; extended by the composite, every layer
  // shows the surface there, so the blend gives it back. Without the extension each layer's
  // pyramid extrapolates its own edge instead, and the mix differs from the surface.
  const std::vector<Layer> layers = ThreeCrops();
  const std::vector<float> surface = TheSurface();
  const float extended = MaxDifference(Tiles(layers, 3, Coarse(layers, 3, 5), 256), surface);
  const float own = MaxDifference(Tiles(layers, 3, Coarse(layers, 3, 5, nullptr, 0), 256), surface);
  std::printf("largest difference from the surface: extended %.5f, not extended %.5f\n", extended,
              own);
  EXPECT_LT(extended, 0.2f * own);
  EXPECT_LT(extended, 2e-3f);  // half a grey level of 8 bits
}

TEST(CoarseBandsTest, OneThreadGivesTheSameBitsAsSeveral) {
  // The composite goes row by row on the threads and the layers are prepared two at a time,
  // while the session adds them in their order: the result cannot depend on the threads. Five
  // layers, so the two slots take turns more than once, at two exposures.
  std::vector<Layer> layers = ThreeCrops();
  layers.push_back(MakeLayer(100, 400, 0, 0, 1.2f));
  layers.push_back(MakeLayer(300, 700, 0, 0, 0.8f));
  const CoarseLevel many = Coarse(layers, 3, 5);
  std::vector<float> one;
  {
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    one = Coarse(layers, 3, 5).rgb;
  }
  ASSERT_EQ(one.size(), many.rgb.size());
  EXPECT_EQ(one, many.rgb);
}

TEST(CoarseBandsTest, TheExtensionReachesAsFarAsTheCoarsestWeights) {
  // The same crops on a finer node grid (level 1: 384 x 256 nodes), with 8 coarse bands whose
  // weights reach some 2^8 nodes past a seam. The extension soffit blend uses for them
  // (CoarseExtensionNodes: 256 nodes) keeps every layer's pyramid on the surface that far; 64
  // nodes, the cap it had before, let the top bands extrapolate the extension's edge.
  const std::vector<Layer> layers = ThreeCrops();
  const std::vector<float> surface = TheSurface();
  ASSERT_EQ(CoarseExtensionNodes(8), 256);
  const float full = MaxDifference(Tiles(layers, 1, Coarse(layers, 1, 8), 256), surface);
  const float capped =
      MaxDifference(Tiles(layers, 1, Coarse(layers, 1, 8, nullptr, 64), 256), surface);
  std::printf("largest difference from the surface: 256 nodes %.5f, 64 nodes %.5f\n", full,
              capped);
  EXPECT_LT(full, 0.7f * capped);  // 0.00077 against 0.00131 when written
  EXPECT_LT(full, 1e-3f);
}

TEST(CoarseBandsTest, AddAloneGivesWhatAddGives) {
  // Layer 0 everywhere, owning x < 600; layer 1 from x = 500, owning the rest. The tiles left
  // of x = 256 (their regions end before 500) have layer 0 as their only owner.
  const std::vector<Layer> both = {MakeLayer(0, kW, 0, 600, 0.9f),
                                   MakeLayer(500, kW, 600, kW, 1.1f)};
  const CoarseLevel coarse = Coarse(both, 3, 5);
  const std::vector<Layer> owner = {both[0]};
  const std::vector<float> added = Tiles(owner, 3, coarse, 256, false);
  const std::vector<float> alone = Tiles(owner, 3, coarse, 256, true);
  float differs = 0, corrected = 0;
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < 256; ++x) {
      for (int c = 0; c < 3; ++c) {
        const size_t i = (size_t(y) * kW + x) * 3 + c;
        differs = std::max(differs, std::fabs(added[i] - alone[i]));
        corrected = std::max(corrected, std::fabs(alone[i] - both[0].rgb[i]));
      }
    }
  }
  EXPECT_LT(differs, 1e-5f);
  // And the coarse stage did change something there: layer 1's exposure pulls it.
  EXPECT_GT(corrected, 1e-3f);
}

TEST(CoarseBandsTest, TheCallersBoxMeansGiveTheSessionsOwnBits) {
  // soffit blend hands each session the first read's box means (BlendLayer::means) instead
  // of letting it sum the pixels again: the same bits, for Add and AddAlone, whatever the
  // tile size (a ragged footprint, so node boxes at the edges are partial).
  std::vector<Layer> layers = {MakeLayer(0, 470, 0, 400, 1.0f), MakeLayer(330, 700, 400, 700, 0.8f)};
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      if (std::hypot(x - 600.0, y - 260.0) > 230) layers[1].valid[size_t(y) * kW + x] = 0;
    }
  }
  std::vector<CoarseLayer> means;
  const CoarseLevel coarse = Coarse(layers, 3, 5, &means);
  for (int tile : {64, 256}) {
    EXPECT_EQ(MaxDifference(Tiles(layers, 3, coarse, tile, false, &means),
                            Tiles(layers, 3, coarse, tile, false)),
              0.0f)
        << tile;
  }
  const std::vector<CoarseLayer> first = {means[0]};
  EXPECT_EQ(MaxDifference(Tiles({layers[0]}, 3, coarse, 256, true, &first),
                          Tiles({layers[0]}, 3, coarse, 256, true)),
            0.0f);
}

TEST(CoarseBandsTest, TopExpansionGivesAddAlonesBits) {
  // The single-owner shortcut of soffit blend: a layer's pixels plus the expansion of (coarse
  // result - its box means) is bit for bit what a session gives after AddAlone, for any
  // rectangle (here not on any tile grid), so blocks that take it agree with tiles that do not.
  const std::vector<Layer> both = {MakeLayer(0, kW, 0, 600, 0.9f),
                                   MakeLayer(500, kW, 600, kW, 1.1f)};
  std::vector<CoarseLayer> means;
  const CoarseLevel coarse = Coarse(both, 3, 5, &means);
  const std::vector<float> alone = Tiles({both[0]}, 3, coarse, 256, true);
  TopExpansion expansion;
  for (const BlendRect r :
       {BlendRect{0, 0, 256, kH}, BlendRect{13, 40, 101, 77}, BlendRect{200, 300, 56, 200}}) {
    expansion.Prepare(3, r.x, r.y, r.width, r.height);
    FillAloneTop(coarse, means[0], &expansion);
    expansion.Run();
    int differs = 0;
    for (int y = 0; y < r.height; ++y) {
      for (int x = 0; x < r.width; ++x) {
        for (int c = 0; c < 3; ++c) {
          const size_t i = (size_t(r.y + y) * kW + r.x + x) * 3 + c;
          const float mine = expansion.row(c, y)[x] + both[0].rgb[i];
          differs += mine != alone[i] ? 1 : 0;
        }
      }
    }
    EXPECT_EQ(differs, 0) << r.x << "," << r.y << " " << r.width << "x" << r.height;
  }
}

// Box means against a plain per-node sum: the same bits, for a layer off the node grid (its
// first and last nodes partly covered), odd and even run lengths, invalid pixels among valid
// ones, 8- and 16-bit colours (their sums are exact in double in any order).
TEST(CoarseLayerMeansTest, AreTheExactMeansOfEachNodesValidPixels) {
  for (const int level : {1, 2, 3, 5}) {
    for (const float steps : {255.0f, 65535.0f}) {
      SCOPED_TRACE(::testing::Message() << "level " << level << ", 1/" << steps);
      const int64_t x0 = -7, y0 = 5, w = 61, h = 23;
      CoarseLayerMeans means(x0, y0, w, h, level);
      const CoarseLayer shape = CoarseLayerShape(x0, y0, w, h, level);
      std::vector<double> sums(static_cast<size_t>(shape.nodes_w * shape.nodes_h * 4), 0.0);
      std::vector<float> rgb(static_cast<size_t>(w * 3));
      std::vector<uint8_t> valid(static_cast<size_t>(w));
      uint32_t state = 12345u;
      const auto next = [&] { return state = state * 1664525u + 1013904223u; };
      for (int64_t y = y0; y < y0 + h; ++y) {
        for (int64_t i = 0; i < w; ++i) {
          valid[size_t(i)] = (next() >> 28) < 12 ? 1 : 0;  // 3 in 4
          for (int c = 0; c < 3; ++c) {
            rgb[size_t(i * 3 + c)] = static_cast<float>((next() >> 16) % (int(steps) + 1)) / steps;
          }
          if (!valid[size_t(i)]) continue;
          const int64_t n = (BoxMeanNode(y, level) - shape.node_y) * shape.nodes_w +
                            BoxMeanNode(x0 + i, level) - shape.node_x;
          for (int c = 0; c < 3; ++c) sums[size_t(n * 4 + c)] += rgb[size_t(i * 3 + c)];
          sums[size_t(n * 4 + 3)] += 1;
        }
        means.AddRow(y, rgb.data(), valid.data());
      }
      const CoarseLayer out = means.Finish();
      ASSERT_EQ(out.nodes_w, shape.nodes_w);
      ASSERT_EQ(out.nodes_h, shape.nodes_h);
      for (size_t n = 0; n < sums.size() / 4; ++n) {
        const double count = sums[n * 4 + 3];
        for (int c = 0; c < 3; ++c) {
          const float want = count > 0 ? static_cast<float>(sums[n * 4 + c] / count) : 0.0f;
          ASSERT_EQ(out.rgb[n * 3 + c], want) << "node " << n << " channel " << c;
        }
        ASSERT_EQ(out.coverage[n], static_cast<float>(count / double(int64_t{1} << (2 * level))));
      }
    }
  }
}

TEST(CoarseLayerMeansTest, SummedSamplesGiveTheSamplesExactMeans) {
  // AddSamples: rows as stored (RGBA and grey + alpha, 8 and 16 bits), valid where alpha is
  // at least half its range. Each node's mean is its valid samples' integer sum over their
  // count, scaled once, and within float rounding of what AddRow gives for the same pixels,
  // whatever order the rows come in.
  // Levels 3 and 4 run the 8-bit RGBA path's groups of eight as well as its ends.
  for (const int level : {1, 3, 4}) {
    for (const bool sixteen : {false, true}) {
      for (const int channels : {4, 2}) {
        SCOPED_TRACE(::testing::Message() << "level " << level << ", " << (sixteen ? 16 : 8)
                                          << " bits, " << channels << " channels");
        const int64_t x0 = -7, y0 = 5, w = 93, h = 37;
        const int max = sixteen ? 65535 : 255;
        CoarseLayerMeans summed(x0, y0, w, h, level), floats(x0, y0, w, h, level);
        const CoarseLayer shape = CoarseLayerShape(x0, y0, w, h, level);
        std::vector<double> sums(static_cast<size_t>(shape.nodes_w * shape.nodes_h * 4), 0.0);
        std::vector<uint16_t> row16(static_cast<size_t>(w * channels));
        std::vector<uint8_t> row8(static_cast<size_t>(w * channels));
        std::vector<std::vector<uint16_t>> rows16;
        std::vector<std::vector<uint8_t>> rows8;
        std::vector<float> rgb(static_cast<size_t>(w * 3));
        std::vector<uint8_t> valid(static_cast<size_t>(w));
        uint32_t state = 777u;
        const auto next = [&] { return state = state * 1664525u + 1013904223u; };
        for (int64_t y = y0; y < y0 + h; ++y) {
          for (int64_t i = 0; i < w; ++i) {
            int v[4];
            for (int c = 0; c < channels; ++c) v[c] = static_cast<int>((next() >> 12) % (max + 1));
            // Alpha on both sides of half, exactly half included.
            if ((next() >> 28) == 0) v[channels - 1] = (max + 1) / 2;
            const bool ok = v[channels - 1] >= (max + 1) / 2;
            for (int c = 0; c < channels; ++c) {
              row16[size_t(i * channels + c)] = static_cast<uint16_t>(v[c]);
              row8[size_t(i * channels + c)] = static_cast<uint8_t>(v[c]);
            }
            valid[size_t(i)] = ok ? 1 : 0;
            for (int c = 0; c < 3; ++c) {
              const int s = v[channels == 4 ? c : 0];
              rgb[size_t(i * 3 + c)] = s * (1.0f / static_cast<float>(max));
            }
            if (!ok) continue;
            const int64_t n = (BoxMeanNode(y, level) - shape.node_y) * shape.nodes_w +
                              BoxMeanNode(x0 + i, level) - shape.node_x;
            for (int c = 0; c < 3; ++c) sums[size_t(n * 4 + c)] += v[channels == 4 ? c : 0];
            sums[size_t(n * 4 + 3)] += 1;
          }
          rows16.push_back(row16);
          rows8.push_back(row8);
          floats.AddRow(y, rgb.data(), valid.data());
        }
        // The odd rows first, then the even ones: the rows may come in any order.
        for (const int parity : {1, 0}) {
          for (int64_t y = y0; y < y0 + h; ++y) {
            if ((y - y0) % 2 != parity) continue;
            const size_t r = static_cast<size_t>(y - y0);
            summed.AddSamples(
                y, sixteen ? reinterpret_cast<const uint8_t*>(rows16[r].data()) : rows8[r].data(),
                sixteen, channels);
          }
        }
        const CoarseLayer out = summed.Finish(), ref = floats.Finish();
        for (size_t n = 0; n < sums.size() / 4; ++n) {
          const double count = sums[n * 4 + 3];
          for (int c = 0; c < 3; ++c) {
            const float want =
                count > 0 ? static_cast<float>(sums[n * 4 + c] / count * (1.0 / max)) : 0.0f;
            ASSERT_EQ(out.rgb[n * 3 + c], want) << "node " << n << " channel " << c;
            ASSERT_NEAR(out.rgb[n * 3 + c], ref.rgb[n * 3 + c], 1e-6f);
          }
          ASSERT_EQ(out.coverage[n], ref.coverage[n]);
        }
      }
    }
  }
}

}  // namespace
}  // namespace soffit
