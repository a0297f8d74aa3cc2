#include "engine/blend/multiband_blender.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace soffit {
namespace {

// One layer's arrays over a canvas held whole in memory: the tests' reference data.
struct TestLayer {
  int w = 0, h = 0;
  std::vector<float> rgb;
  std::vector<float> weight;
  std::vector<uint8_t> valid;
  TestLayer(int w_, int h_)
      : w(w_), h(h_), rgb(size_t(w_) * h_ * 3), weight(size_t(w_) * h_), valid(size_t(w_) * h_) {}
  BlendLayer View() const { return {rgb.data(), weight.data(), valid.data()}; }
  // The same layer over the sub-rectangle [x, x+cw) x [y, y+ch); outside the canvas invalid.
  TestLayer Crop(int x, int y, int cw, int ch) const {
    TestLayer c(cw, ch);
    for (int j = 0; j < ch; ++j) {
      for (int i = 0; i < cw; ++i) {
        const int sx = x + i, sy = y + j;
        if (sx < 0 || sy < 0 || sx >= w || sy >= h) continue;
        const size_t s = size_t(sy) * w + sx, d = size_t(j) * cw + i;
        for (int k = 0; k < 3; ++k) c.rgb[d * 3 + k] = rgb[s * 3 + k];
        c.weight[d] = weight[s];
        c.valid[d] = valid[s];
      }
    }
    return c;
  }
};

std::vector<BlendLayer> Views(const std::vector<TestLayer>& layers) {
  std::vector<BlendLayer> v;
  for (const auto& l : layers) v.push_back(l.View());
  return v;
}

// A texture with structure at every scale (so every band carries something) plus a per-layer
// brightness gain, like two exposures of one surface.
float Texture(int x, int y, int c, float gain) {
  const float v = 0.5f + 0.2f * std::sin(0.013f * x + 0.7f * c) * std::cos(0.011f * y) +
                  0.1f * std::sin(0.21f * x + 0.17f * y) +
                  0.08f * std::sin(1.3f * x + 0.9f * y + c);
  return std::clamp(v * gain, 0.0f, 1.0f);
}

// Three overlapping footprints (a disc and two rectangles) on a w x h canvas; each pixel is
// owned by the valid layer farthest inside its footprint (a pointwise nearest-feature rule).
std::vector<TestLayer> ThreeLayers(int w, int h) {
  std::vector<TestLayer> layers(3, TestLayer(w, h));
  const float gains[3] = {1.0f, 0.85f, 1.12f};
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> junk(0.0f, 1.0f);
  std::vector<float> depth(3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      const float disc = 0.42f * w - std::hypot(x - 0.45f * w, y - 0.5f * h);
      const float r1 = std::min({x - 0.40f * w, 0.98f * w - x, y - 0.05f * h, 0.70f * h - y});
      const float r2 = std::min({x - 0.10f * w, 0.90f * w - x, y - 0.55f * h, 0.99f * h - y});
      depth = {disc, r1, r2};
      int owner = -1;
      for (int k = 0; k < 3; ++k) {
        TestLayer& l = layers[k];
        l.valid[i] = depth[k] > 0 ? 1 : 0;
        for (int c = 0; c < 3; ++c) {
          // Invalid pixels hold junk: the blender must never look at them.
          l.rgb[i * 3 + c] = l.valid[i] ? Texture(x, y, c, gains[k]) : junk(rng);
        }
        if (l.valid[i] && (owner < 0 || depth[k] > depth[owner])) owner = k;
      }
      if (owner >= 0) layers[owner].weight[i] = 1.0f;
    }
  }
  return layers;
}

TEST(MultiBandBlenderTest, TwoConstantLayersBlendToASmoothRampWithoutOvershoot) {
  const int w = 512, h = 64, seam = 256;
  const float a[3] = {0.2f, 0.4f, 0.6f}, b[3] = {0.8f, 0.5f, 0.1f};
  std::vector<TestLayer> layers(2, TestLayer(w, h));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      layers[0].valid[i] = x < seam + 100;
      layers[1].valid[i] = x >= seam - 100;
      layers[x < seam ? 0 : 1].weight[i] = 1.0f;
      for (int c = 0; c < 3; ++c) {
        layers[0].rgb[i * 3 + c] = layers[0].valid[i] ? a[c] : 0.0f;
        layers[1].rgb[i * 3 + c] = layers[1].valid[i] ? b[c] : 1.0f;
      }
    }
  }
  const int bands = 4;
  MultiBandBlender blender({bands});
  std::vector<float> out(size_t(w) * h * 3), alpha(size_t(w) * h);
  blender.Blend(0, 0, w, h, Views(layers), out.data(), alpha.data());

  const int reach = BlendHalo(bands);
  for (int y = 0; y < h; ++y) {
    for (int c = 0; c < 3; ++c) {
      const float lo = std::min(a[c], b[c]) - 1e-5f, hi = std::max(a[c], b[c]) + 1e-5f;
      const float dir = b[c] > a[c] ? 1.0f : -1.0f;
      float largest_step = 0.0f;
      for (int x = 0; x < w; ++x) {
        const float v = out[(size_t(y) * w + x) * 3 + c];
        ASSERT_GE(v, lo) << "x " << x << " y " << y << " c " << c;
        ASSERT_LE(v, hi) << "x " << x << " y " << y << " c " << c;
        if (x < seam - reach) {
          ASSERT_NEAR(v, a[c], 1e-5f) << x;
        }
        if (x >= seam + reach) {
          ASSERT_NEAR(v, b[c], 1e-5f) << x;
        }
        if (x > 0) {
          const float step = (v - out[(size_t(y) * w + x - 1) * 3 + c]) * dir;
          ASSERT_GE(step, -1e-5f) << "ramp not monotone at x " << x;  // a ramp, no ripples
          largest_step = std::max(largest_step, step);
        }
      }
      // A hard seam would jump the whole difference in one pixel; the coarsest band spreads
      // it over about 2^bands pixels or more.
      if (a[c] != b[c]) {
        EXPECT_LT(largest_step, std::fabs(b[c] - a[c]) / 8) << c;
      }
    }
    for (int x = 0; x < w; ++x) ASSERT_EQ(alpha[size_t(y) * w + x], 1.0f);
  }
  // The seam sits halfway.
  for (int c = 0; c < 3; ++c) {
    const float mid = 0.5f * (out[(size_t(h / 2) * w + seam - 1) * 3 + c] +
                              out[(size_t(h / 2) * w + seam) * 3 + c]);
    EXPECT_NEAR(mid, 0.5f * (a[c] + b[c]), 0.05f * std::fabs(b[c] - a[c]) + 1e-5f) << c;
  }
}

TEST(MultiBandBlenderTest, ASingleLayerPassesThroughUnchanged) {
  const int w = 300, h = 220;
  TestLayer layer(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      // An irregular footprint: a disc with a notch, touching the region's edge.
      const bool in = std::hypot(x - 170.0, y - 100.0) < 140.0 && !(x > 120 && x < 140 && y < 90);
      layer.valid[i] = in;
      layer.weight[i] = in ? 1.0f : 0.0f;
      for (int c = 0; c < 3; ++c) layer.rgb[i * 3 + c] = in ? Texture(x, y, c, 1.0f) : 0.9f;
    }
  }
  for (int bands : {0, 1, 3, 6}) {
    MultiBandBlender blender({bands});
    std::vector<float> out(size_t(w) * h * 3), alpha(size_t(w) * h);
    blender.Blend(0, 0, w, h, {layer.View()}, out.data(), alpha.data());
    double worst = 0;
    for (size_t i = 0; i < size_t(w) * h; ++i) {
      ASSERT_EQ(alpha[i], layer.valid[i] ? 1.0f : 0.0f) << i;
      for (int c = 0; c < 3; ++c) {
        const float want = layer.valid[i] ? layer.rgb[i * 3 + c] : 0.0f;
        worst = std::max(worst, double(std::fabs(out[i * 3 + c] - want)));
      }
    }
    EXPECT_LT(worst, 2e-6) << "bands " << bands;
  }
}

// The contract the renderer relies on: a tile blended with BlendHalo() of context gives the
// pixels the whole region gives, wherever the tile borders fall. A smaller halo must not.
double WorstTileDifference(int halo_px, int bands, bool use_session) {
  const int n = 1024, tile = 256;
  // Canvas coordinates of the test canvas's origin: a multiple of 2^bands away from 0, so the
  // absolute grid anchoring is exercised, not just the region-local one.
  const int64_t ox = int64_t{3} << bands, oy = int64_t{5} << bands;
  const std::vector<TestLayer> layers = ThreeLayers(n, n);
  MultiBandBlender blender({bands});
  std::vector<float> whole(size_t(n) * n * 3);
  blender.Blend(ox, oy, n, n, Views(layers), whole.data(), nullptr);

  double worst = 0;
  BlendScratch scratch;
  for (int ty = 0; ty < n; ty += tile) {
    for (int tx = 0; tx < n; tx += tile) {
      // The region: tile + halo, clipped to the canvas (outside it nothing is valid).
      const int x0 = std::max(0, tx - halo_px), y0 = std::max(0, ty - halo_px);
      const int x1 = std::min(n, tx + tile + halo_px), y1 = std::min(n, ty + tile + halo_px);
      std::vector<TestLayer> crops;
      for (const auto& l : layers) crops.push_back(l.Crop(x0, y0, x1 - x0, y1 - y0));
      std::vector<float> out(size_t(tile) * tile * 3);
      if (use_session) {
        MultiBandBlender::Session s(blender, ox + x0, oy + y0, x1 - x0, y1 - y0,
                                    BlendRect{tx - x0, ty - y0, tile, tile}, &scratch);
        for (const auto& c : crops) s.Add(c.View());
        s.Finish(out.data(), nullptr);
      } else {
        std::vector<float> region(size_t(x1 - x0) * (y1 - y0) * 3);
        blender.Blend(ox + x0, oy + y0, x1 - x0, y1 - y0, Views(crops), region.data(), nullptr);
        for (int y = 0; y < tile; ++y) {
          std::copy_n(&region[(size_t(ty - y0 + y) * (x1 - x0) + (tx - x0)) * 3], tile * 3,
                      &out[size_t(y) * tile * 3]);
        }
      }
      for (int y = 0; y < tile; ++y) {
        for (int x = 0; x < tile * 3; ++x) {
          const double d = std::fabs(out[size_t(y) * tile * 3 + x] -
                                     whole[(size_t(ty + y) * n + tx) * 3 + x]);
          worst = std::max(worst, d);
        }
      }
    }
  }
  return worst;
}

TEST(MultiBandBlenderTest, TilesWithBlendHaloMatchTheWholeRegion) {
  const int bands = 5;
  EXPECT_LE(WorstTileDifference(BlendHalo(bands), bands, false), 1e-4);
  EXPECT_LE(WorstTileDifference(BlendHalo(bands), bands, true), 1e-4);
}

TEST(MultiBandBlenderTest, GridAlignedTilesNeedOnlyTheAlignedHalo) {
  // 256-pixel tiles at multiples of 256 lie on the 2^5 grid: 3 x 2^5 of context is enough
  // for the Session form (which computes only the tile), and a little less is not.
  const int bands = 5;
  EXPECT_LE(WorstTileDifference(BlendHaloAligned(bands), bands, true), 1e-4);
  EXPECT_GT(WorstTileDifference(BlendHaloAligned(bands) - 32, bands, true), 1e-4);
}

TEST(MultiBandBlenderTest, TilesWithTooLittleHaloDiffer) {
  // The property above is not vacuous: with a quarter of the halo tiles see their borders.
  const int bands = 5;
  EXPECT_GT(WorstTileDifference(BlendHalo(bands) / 4, bands, true), 1e-3);
}

TEST(MultiBandBlenderTest, InvalidPixelsDoNotDarkenFootprintEdges) {
  // Two layers of the same colour with ragged footprints; their invalid pixels hold black
  // (and, in the second pass, white). The union must come out that colour everywhere.
  const int w = 400, h = 300;
  const float colour[3] = {0.7f, 0.55f, 0.35f};
  for (float junk : {0.0f, 1.0f}) {
    std::vector<TestLayer> layers(2, TestLayer(w, h));
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y) * w + x;
        const bool a = std::hypot(x - 140.0, y - 150.0) < 120.0 + 8 * std::sin(y * 0.3);
        const bool b = x > 180 + 10 * std::sin(y * 0.2) && x < 380 && y > 20 && y < 280;
        layers[0].valid[i] = a;
        layers[1].valid[i] = b;
        if (a && (!b || x < 220)) layers[0].weight[i] = 1.0f;
        else if (b) layers[1].weight[i] = 1.0f;
        for (int k = 0; k < 2; ++k) {
          for (int c = 0; c < 3; ++c) {
            layers[k].rgb[i * 3 + c] = layers[k].valid[i] ? colour[c] : junk;
          }
        }
      }
    }
    MultiBandBlender blender({5});
    std::vector<float> out(size_t(w) * h * 3), alpha(size_t(w) * h);
    blender.Blend(0, 0, w, h, Views(layers), out.data(), alpha.data());
    for (size_t i = 0; i < size_t(w) * h; ++i) {
      const bool covered = layers[0].valid[i] || layers[1].valid[i];
      ASSERT_EQ(alpha[i], covered ? 1.0f : 0.0f);
      for (int c = 0; c < 3; ++c) {
        ASSERT_NEAR(out[i * 3 + c], covered ? colour[c] : 0.0f, 1e-5f)
            << "pixel " << i % w << "," << i / w << " junk " << junk;
      }
    }
  }
}

TEST(MultiBandBlenderTest, SessionOverASubRectangleEqualsTheWholeBlend) {
  const int n = 320;
  const std::vector<TestLayer> layers = ThreeLayers(n, n);
  MultiBandBlender blender({4});
  std::vector<float> whole(size_t(n) * n * 3), whole_alpha(size_t(n) * n);
  blender.Blend(0, 0, n, n, Views(layers), whole.data(), whole_alpha.data());
  BlendScratch scratch;
  const BlendRect r{37, 101, 150, 77};
  // Layers in reverse order: the result must not depend on it beyond rounding.
  MultiBandBlender::Session s(blender, 0, 0, n, n, r, &scratch);
  for (int k = 2; k >= 0; --k) s.Add(layers[k].View());
  std::vector<float> out(size_t(r.width) * r.height * 3), alpha(size_t(r.width) * r.height);
  s.Finish(out.data(), alpha.data());
  for (int y = 0; y < r.height; ++y) {
    for (int x = 0; x < r.width; ++x) {
      const size_t o = size_t(y) * r.width + x, i = size_t(r.y + y) * n + r.x + x;
      ASSERT_EQ(alpha[o], whole_alpha[i]);
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(out[o * 3 + c], whole[i * 3 + c], 1e-5f);
    }
  }
  EXPECT_GT(scratch.bytes(), 0);
  EXPECT_LE(scratch.bytes(), MultiBandBlender::ScratchBytes(n, n, r.width, r.height, 4) + 64);
}

// Two descriptions of the same layers over an n x n region blend to the same bits (at 0, 3
// and 5 bands), and cover something.
void ExpectTheSameBlend(int n, const std::vector<BlendLayer>& a_layers,
                        const std::vector<BlendLayer>& b_layers) {
  for (int bands : {0, 3, 5}) {
    MultiBandBlender blender({bands});
    std::vector<float> a(size_t(n) * n * 3), a_alpha(size_t(n) * n);
    std::vector<float> b(a.size()), b_alpha(a_alpha.size());
    blender.Blend(0, 0, n, n, a_layers, a.data(), a_alpha.data());
    blender.Blend(0, 0, n, n, b_layers, b.data(), b_alpha.data());
    ASSERT_EQ(a, b) << bands << " bands";
    ASSERT_EQ(a_alpha, b_alpha) << bands << " bands";
    ASSERT_GT(*std::max_element(a_alpha.begin(), a_alpha.end()), 0.0f);
  }
}

// The renderer gives the blender one owner array for all layers instead of a weight per
// layer: the same blend, bit for bit, since the weights are exactly 0 and 1 either way.
TEST(MultiBandBlenderTest, AnOwnerArrayBlendsAsTheWeightsItStandsFor) {
  const int n = 256;
  std::vector<TestLayer> layers = ThreeLayers(n, n);
  std::vector<int32_t> owner(size_t(n) * n, -1);
  for (size_t i = 0; i < owner.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (layers[k].weight[i] > 0.0f) owner[i] = k;
    }
  }
  // A pixel some layer owns where it is not valid must weigh nothing, as with the weights.
  owner[size_t(n) * n - 1] = 0;
  layers[0].weight[size_t(n) * n - 1] = 1.0f;
  ASSERT_EQ(layers[0].valid[size_t(n) * n - 1], 0);
  std::vector<BlendLayer> by_owner = Views(layers);
  for (int k = 0; k < 3; ++k) {
    by_owner[k].weight = nullptr;
    by_owner[k].owner = owner.data();
    by_owner[k].owner_id = k;
  }
  ExpectTheSameBlend(n, Views(layers), by_owner);
  // Neither weights nor owners: refused.
  by_owner[1].owner = nullptr;
  MultiBandBlender blender({3});
  std::vector<float> out(size_t(n) * n * 3), alpha(size_t(n) * n);
  EXPECT_THROW(blender.Blend(0, 0, n, n, by_owner, out.data(), alpha.data()), StatusError);
}

// A layer may come as arrays over its own rectangle of the region (BlendLayer::rect_*): the
// coarse stage so holds one layer's box, not the node canvas. Invalid outside it, so the
// blend is the one over whole-region arrays, bit for bit.
TEST(MultiBandBlenderTest, ArraysOverTheLayersOwnRectangleBlendAsTheWholeRegionsArrays) {
  const int n = 288;
  const std::vector<TestLayer> layers = ThreeLayers(n, n);
  // Each layer's valid box, grown by a few pixels (invalid margins are allowed) and cut to
  // the region; layer 1's rows are also wider than its rectangle (stride).
  std::vector<TestLayer> crops;
  std::vector<BlendLayer> views;
  for (int k = 0; k < 3; ++k) {
    int x0 = n, y0 = n, x1 = 0, y1 = 0;
    for (int y = 0; y < n; ++y) {
      for (int x = 0; x < n; ++x) {
        if (!layers[k].valid[size_t(y) * n + x]) continue;
        x0 = std::min(x0, x), y0 = std::min(y0, y);
        x1 = std::max(x1, x + 1), y1 = std::max(y1, y + 1);
      }
    }
    x0 = std::max(0, x0 - 3), y0 = std::max(0, y0 - 5);
    x1 = std::min(n, x1 + 2), y1 = std::min(n, y1 + 1);
    ASSERT_TRUE(x1 - x0 < n || y1 - y0 < n) << "layer " << k << " fills the region";
    const int pad = k == 1 ? 7 : 0;
    crops.push_back(layers[k].Crop(x0, y0, x1 - x0 + pad, y1 - y0));
    BlendLayer v;
    v.stride = x1 - x0 + pad;
    v.rect_x = x0, v.rect_y = y0, v.rect_w = x1 - x0, v.rect_h = y1 - y0;
    views.push_back(v);
  }
  for (int k = 0; k < 3; ++k) {
    views[k].rgb = crops[k].rgb.data();
    views[k].weight = crops[k].weight.data();
    views[k].valid = crops[k].valid.data();
  }
  ExpectTheSameBlend(n, Views(layers), views);
  // A rectangle reaching past the region is refused.
  views[0].rect_w = n;
  MultiBandBlender blender({3});
  std::vector<float> out(size_t(n) * n * 3), alpha(size_t(n) * n);
  EXPECT_THROW(blender.Blend(0, 0, n, n, views, out.data(), alpha.data()), std::exception);
}

// A session told how large its layers are (the coarse stage: layers far smaller than its node
// canvas) holds one layer's pyramid over that layer's own boxes: the same blend, bit for bit,
// in a fraction of the scratch; a layer larger than the bound is refused.
TEST(MultiBandBlenderTest, ASessionBoundedByItsLayersSizeBlendsTheSame) {
  const int n = 640, m = 200;  // the layers' own canvas, placed in the middle of the region
  const std::vector<TestLayer> small = ThreeLayers(m, m);
  std::vector<TestLayer> layers;
  for (const TestLayer& l : small) layers.push_back(l.Crop(-220, -230, n, n));
  for (int bands : {2, 6}) {
    MultiBandBlender blender({bands});
    const BlendRect all{0, 0, n, n};
    std::vector<float> a(size_t(n) * n * 3), a_alpha(size_t(n) * n);
    std::vector<float> b(a.size()), b_alpha(a_alpha.size());
    BlendScratch whole, bounded;
    {
      MultiBandBlender::Session s(blender, 0, 0, n, n, all, &whole);
      for (const TestLayer& l : layers) s.Add(l.View());
      s.Finish(a.data(), a_alpha.data());
    }
    {
      MultiBandBlender::Session s(blender, 0, 0, n, n, all, &bounded, nullptr, m, m);
      for (const TestLayer& l : layers) s.Add(l.View());
      s.Finish(b.data(), b_alpha.data());
    }
    ASSERT_EQ(a, b) << bands << " bands";
    ASSERT_EQ(a_alpha, b_alpha) << bands << " bands";
    ASSERT_GT(*std::max_element(a_alpha.begin(), a_alpha.end()), 0.0f);
    EXPECT_LT(bounded.bytes(), whole.bytes() * 3 / 4) << bands << " bands";
    EXPECT_LE(bounded.bytes(), MultiBandBlender::ScratchBytes(n, n, n, n, bands, m, m) + 64);
  }
  // A layer whose valid box is wider than the bound.
  MultiBandBlender blender({3});
  BlendScratch scratch;
  MultiBandBlender::Session s(blender, 0, 0, n, n, BlendRect{0, 0, n, n}, &scratch, nullptr,
                              m / 2, m);
  EXPECT_THROW(s.Add(layers[0].View()), std::exception);
}

TEST(MultiBandBlenderTest, BlendingHidesAGainStepAcrossTheSeam) {
  // Two exposures of one texture (gain 1 and 0.8): a hard cut shows the step, the blend
  // spreads it, so the largest column-to-column jump of the row means falls a lot.
  const int w = 512, h = 128, seam = 256;
  std::vector<TestLayer> layers(2, TestLayer(w, h));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      for (int k = 0; k < 2; ++k) {
        layers[k].valid[i] = 1;
        for (int c = 0; c < 3; ++c) layers[k].rgb[i * 3 + c] = Texture(x, y, c, k ? 0.8f : 1.0f);
      }
      layers[x < seam ? 0 : 1].weight[i] = 1.0f;
    }
  }
  const auto seam_jump = [&](int bands) {
    MultiBandBlender blender({bands});
    std::vector<float> out(size_t(w) * h * 3);
    blender.Blend(0, 0, w, h, Views(layers), out.data(), nullptr);
    std::vector<double> column(w, 0.0);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) column[x] += out[(size_t(y) * w + x) * 3 + 1] / h;
    }
    return std::fabs(column[seam] - column[seam - 1]);
  };
  const double hard = seam_jump(0);  // bands 0 with binary weights: a hard cut
  const double blended = seam_jump(6);
  EXPECT_GT(hard, 0.05);
  EXPECT_LT(blended, hard / 10);
}

TEST(MultiBandBlenderTest, BandsForOverlapIsMonotoneAndBounded) {
  int previous = 0;
  for (double overlap = 0.5; overlap < 1e6; overlap *= 1.07) {
    const int b = BandsForOverlap(overlap);
    ASSERT_GE(b, previous) << overlap;
    ASSERT_GE(b, 1);
    ASSERT_LE(b, 10);
    if (overlap >= 2 && b > 1) {
      ASSERT_LE(std::ldexp(1.0, b), overlap) << overlap;
    }
    previous = b;
  }
  EXPECT_EQ(BandsForOverlap(std::nan("")), 1);
  EXPECT_EQ(BandsForOverlap(1e9), 10);
  EXPECT_EQ(BandsForOverlap(256), 6);
}

TEST(MultiBandBlenderTest, RejectsBadOptionsAndUnanchoredOrigins) {
  EXPECT_FALSE(MultiBandOptions{11}.Check().ok());
  EXPECT_FALSE(MultiBandOptions{-1}.Check().ok());
  EXPECT_THROW(MultiBandBlender({11}), StatusError);
  MultiBandBlender blender({3});
  TestLayer l(16, 16);
  std::vector<float> out(16 * 16 * 3);
  EXPECT_THROW(blender.Blend(4, 0, 16, 16, {l.View()}, out.data(), nullptr), StatusError);
  EXPECT_NO_THROW(blender.Blend(-8, 16, 16, 16, {l.View()}, out.data(), nullptr));
  EXPECT_EQ(BlendHalo(0), 0);
  EXPECT_EQ(BlendHalo(5) % 32, 0);
}

}  // namespace
}  // namespace soffit
