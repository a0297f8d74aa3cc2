// TileRenderer on a synthetic survey: the canvas is the same whatever the tile size and the
// thread count (also with a blender that reads context, through the halo); owners partition
// the covered pixels; the canvas matches the true texture (PSNR), better with the
// photometric correction than without, and its seams step less.
#include "engine/render/tile_renderer.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <set>
#include <vector>

#include "engine/render/graph_cut_seams.h"
#include "engine/render/multiband_region_blender.h"
#include "engine/render/reference_blend.h"
#include "engine/render/seam_owner.h"
#include "engine/render/srgb_transfer.h"
#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/synth/synth_canvas_render.h"
#include "tools/synth/synth_truth.h"
#include "tools/synth/truth_alignment.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::RunSoffit;

// A blender whose result reads context: the reference blend, then a box mean over the covered
// pixels within kHalo. A renderer that forgot the halo, or cropped the wrong pixels, would
// give tile borders away.
class BoxHaloBlender final : public RegionBlender {
 public:
  static constexpr int kHalo = 3;
  int halo() const override { return kHalo; }
  int64_t origin_multiple() const override { return 4; }
  int bands() const override { return 2; }
  std::string name() const override { return "box halo (test)"; }
  int64_t ScratchBytes(int w, int h, int, int, int) const override {
    return int64_t{w} * h * 16;
  }
  void Blend(int64_t ox, int64_t oy, int w, int h, BlendRect out,
             const std::vector<BlendLayer>& layers, float* out_rgb,
             float* out_alpha) const override {
    std::vector<float> rgb(static_cast<size_t>(w) * h * 3), alpha(static_cast<size_t>(w) * h);
    ReferenceBlend(2, ox, oy, w, h, layers, rgb.data(), alpha.data());
    for (int y = out.y; y < out.y + out.height; ++y) {
      for (int x = out.x; x < out.x + out.width; ++x) {
        double sum[3] = {0, 0, 0};
        int n = 0;
        for (int v = std::max(0, y - kHalo); v <= std::min(h - 1, y + kHalo); ++v) {
          for (int u = std::max(0, x - kHalo); u <= std::min(w - 1, x + kHalo); ++u) {
            const size_t q = static_cast<size_t>(v) * w + u;
            if (alpha[q] <= 0) continue;
            for (int c = 0; c < 3; ++c) sum[c] += rgb[q * 3 + c];
            ++n;
          }
        }
        const size_t p = static_cast<size_t>(y) * w + x;
        const size_t o = static_cast<size_t>(y - out.y) * out.width + (x - out.x);
        for (int c = 0; c < 3; ++c)
          out_rgb[o * 3 + c] = n > 0 ? static_cast<float>(sum[c] / n) : 0.0f;
        out_alpha[o] = alpha[p];
      }
    }
  }
};

class TileRendererTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::path(::testing::TempDir()) /
            ("soffit_tile_renderer_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    const auto r = RunSoffit("-q synth --preset tiny -o '" + (root_ / "survey").string() + "'");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    truth_ = new SynthTruth(LoadSynthTruth(root_ / "survey").value());
    survey_ = new Survey(LoadSurvey(root_ / "survey" / "survey.json").value());
    alignment_ = new Alignment(AlignmentFromTruth(*truth_));
    for (const SurveyImage& im : survey_->images) files_.push_back(im.file);
    index_ = new FootprintIndex(FootprintIndex::Build(*alignment_, survey_->cameras).value());
    ImageReaderOptions ro;
    ro.automip = true;
    reader_ = new ImageReader(ro);
    const PhotometricInputs in{alignment_, &survey_->cameras, &files_, index_, reader_};
    photometric_ = new PhotometricModel(EstimatePhotometric(in, {}).value());
  }
  static void TearDownTestSuite() {
    delete photometric_;
    delete reader_;
    delete index_;
    delete alignment_;
    delete survey_;
    delete truth_;
    fs::remove_all(root_);
  }

  static std::unique_ptr<TileWarper> Warper(bool photometric,
                                            Interpolation k = Interpolation::kBilinear) {
    TileWarperOptions o;
    o.interpolation = k;
    return TileWarper::Create(*alignment_, survey_->cameras, files_, reader_,
                              photometric ? photometric_ : nullptr, o)
        .value();
  }

  // Graph-cut seam labels at `scale`, from the images warped onto the reduced canvases as
  // `soffit render` does it.
  static SeamLabels GraphCutLabels(int scale, GraphCutSeamSummary* summary) {
    std::vector<std::pair<int, std::unique_ptr<TileWarper>>> warpers;
    TileWarper::Scratch scratch;
    const ReducedWarp warp = [&](int image, int s, const PixelRect& cells, WarpedLayer* out) {
      for (auto& w : warpers) {
        if (w.first == s) return w.second->Warp(image, cells, &scratch, out);
      }
      warpers.emplace_back(s, TileWarper::Create(ScaledAlignment(*alignment_, s),
                                                 survey_->cameras, files_, reader_,
                                                 photometric_, {})
                                  .value());
      return warpers.back().second->Warp(image, cells, &scratch, out);
    };
    return FindGraphCutSeams(*alignment_, survey_->cameras, scale, warp, {}, summary).value();
  }

  // The whole canvas, RGBA8, rendered in tiles of `ts` on `threads` threads.
  static std::vector<uint8_t> RenderCanvas(const TileRenderer& renderer, int64_t ts, int threads) {
    const int64_t w = alignment_->canvas.width, h = alignment_->canvas.height;
    std::vector<uint8_t> out(static_cast<size_t>(w * h * 4));
    const int64_t tx = (w + ts - 1) / ts, ty = (h + ts - 1) / ts;
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    tbb::parallel_for(int64_t{0}, tx * ty, [&](int64_t i) {
      const PixelRect tile{(i % tx) * ts, (i / tx) * ts, std::min(ts, w - (i % tx) * ts),
                           std::min(ts, h - (i / tx) * ts)};
      TileRenderer::Scratch scratch;
      EXPECT_TRUE(
          renderer.RenderRgba8(tile, &scratch, out.data() + (tile.y * w + tile.x) * 4, w * 4).ok());
    });
    return out;
  }

  static int MaxDifference(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
    int worst = 0;
    for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(int(a[i]) - int(b[i])));
    return worst;
  }

  // PSNR (dB, 8-bit) of the covered pixels against the true texture; with `fit_gain` the
  // canvas is first scaled, per channel in linear light, by the least-squares factor (the
  // survey's mean exposure and white balance, which a mosaic cannot know).
  static double Psnr(const std::vector<uint8_t>& canvas, const Raster8& truth, bool fit_gain) {
    const int64_t w = alignment_->canvas.width, h = alignment_->canvas.height;
    double scale[3] = {1, 1, 1};
    if (fit_gain) {
      for (int c = 0; c < 3; ++c) {
        double st = 0, ss = 0;
        for (int64_t p = 0; p < w * h; ++p) {
          if (canvas[static_cast<size_t>(p) * 4 + 3] == 0) continue;
          const double s = SrgbDecode(canvas[static_cast<size_t>(p) * 4 + c] / 255.0);
          st += s * SrgbDecode(truth.pixels[static_cast<size_t>(p) * 3 + c] / 255.0);
          ss += s * s;
        }
        scale[c] = st / ss;
      }
    }
    double se = 0;
    int64_t n = 0;
    for (int64_t p = 0; p < w * h; ++p) {
      if (canvas[static_cast<size_t>(p) * 4 + 3] == 0) continue;
      for (int c = 0; c < 3; ++c) {
        const double s = SrgbDecode(canvas[static_cast<size_t>(p) * 4 + c] / 255.0) * scale[c];
        const double e = 255 * SrgbEncode(s) - truth.pixels[static_cast<size_t>(p) * 3 + c];
        se += e * e;
        ++n;
      }
    }
    return 10 * std::log10(255.0 * 255.0 / (se / n));
  }

  static fs::path root_;
  static SynthTruth* truth_;
  static Survey* survey_;
  static Alignment* alignment_;
  static std::vector<fs::path> files_;
  static FootprintIndex* index_;
  static ImageReader* reader_;
  static PhotometricModel* photometric_;
};

fs::path TileRendererTest::root_;
SynthTruth* TileRendererTest::truth_ = nullptr;
Survey* TileRendererTest::survey_ = nullptr;
Alignment* TileRendererTest::alignment_ = nullptr;
std::vector<fs::path> TileRendererTest::files_;
FootprintIndex* TileRendererTest::index_ = nullptr;
ImageReader* TileRendererTest::reader_ = nullptr;
PhotometricModel* TileRendererTest::photometric_ = nullptr;

TEST_F(TileRendererTest, TheCanvasDoesNotDependOnTileSizeOrThreads) {
  const auto warper = Warper(true);
  const ReferenceBlender reference(3);
  const TileRenderer renderer(index_, warper.get(), &reference);
  const std::vector<uint8_t> a = RenderCanvas(renderer, 256, 1);
  const std::vector<uint8_t> b = RenderCanvas(renderer, 1024, 2);
  const std::vector<uint8_t> c = RenderCanvas(renderer, 100, 2);
  std::printf("reference blend: max difference 256/1 thread vs 1024/2 threads %d, vs 100/2 %d\n",
              MaxDifference(a, b), MaxDifference(a, c));
  EXPECT_LE(MaxDifference(a, b), 1);
  EXPECT_LE(MaxDifference(a, c), 1);

  const BoxHaloBlender halo;
  const TileRenderer with_halo(index_, warper.get(), &halo);
  const std::vector<uint8_t> d = RenderCanvas(with_halo, 64, 2);
  const std::vector<uint8_t> e = RenderCanvas(with_halo, 512, 1);
  std::printf("halo blend: max difference 64 vs 512 tiles %d\n", MaxDifference(d, e));
  EXPECT_LE(MaxDifference(d, e), 1);
  // The halo blender really reads its neighbours (else the check above proves nothing).
  EXPECT_GT(MaxDifference(a, d), 10);
}

TEST_F(TileRendererTest, GraphCutSeamsDoNotDependOnTileSizeOrThreads) {
  // Multi-band blending (its halo) over graph-cut owners.
  const auto warper = Warper(true);
  GraphCutSeamSummary summary;
  const SeamLabels labels = GraphCutLabels(8, &summary);
  std::printf("graph cut: %d of %d pairs cut, %lld free cells, %lld relabels, %.3f s\n",
              summary.pairs_cut, summary.pairs, static_cast<long long>(summary.free_cells),
              static_cast<long long>(summary.relabels), summary.seconds);
  EXPECT_GT(summary.pairs_cut, 10);
  EXPECT_GT(summary.relabels, 0);
  const MultiBandRegionBlender multiband(4);
  const TileRenderer renderer(index_, warper.get(), &multiband, &labels);
  const std::vector<uint8_t> a = RenderCanvas(renderer, 256, 1);
  const std::vector<uint8_t> b = RenderCanvas(renderer, 1024, 2);
  const std::vector<uint8_t> c = RenderCanvas(renderer, 96, 2);
  std::printf("graph cut, 4 bands: max difference 256/1 thread vs 1024/2 threads %d, vs 96/2 %d\n",
              MaxDifference(a, b), MaxDifference(a, c));
  EXPECT_LE(MaxDifference(a, b), 1);
  EXPECT_LE(MaxDifference(a, c), 1);
  // The labels are in effect: the canvas differs from the nearest-feature one.
  const TileRenderer nearest(index_, warper.get(), &multiband);
  EXPECT_GT(MaxDifference(a, RenderCanvas(nearest, 512, 2)), 0);
}

TEST_F(TileRendererTest, GraphCutSeamsCrossFewerCracks) {
  // Seam pixels (a right or lower neighbour with another owner) on the true crack mask, grown
  // by one pixel, with nearest-feature and with graph-cut seams.
  const auto warper = Warper(true);
  const ReferenceBlender reference;
  const SeamLabels labels = GraphCutLabels(8, nullptr);
  const int64_t w = alignment_->canvas.width, h = alignment_->canvas.height;
  const Raster8 mask = RenderCrackMask(*truth_->scene.surface, truth_->canvas,
                                       {0, 0, static_cast<int>(w), static_cast<int>(h)});
  const auto crack = [&](int64_t x, int64_t y) {
    for (int64_t v = std::max<int64_t>(0, y - 1); v <= std::min(h - 1, y + 1); ++v) {
      for (int64_t u = std::max<int64_t>(0, x - 1); u <= std::min(w - 1, x + 1); ++u) {
        if (mask.pixels[static_cast<size_t>(v * w + u)] != 0) return true;
      }
    }
    return false;
  };
  int64_t seam[2] = {0, 0}, on_crack[2] = {0, 0};
  for (int pass = 0; pass < 2; ++pass) {
    const TileRenderer renderer(index_, warper.get(), &reference, pass == 0 ? nullptr : &labels);
    std::vector<float> rgb(static_cast<size_t>(w * h) * 3), alpha(static_cast<size_t>(w * h));
    std::vector<int32_t> owner(static_cast<size_t>(w * h));
    TileRenderer::Scratch scratch;
    ASSERT_TRUE(
        renderer.RenderLinear({0, 0, w, h}, &scratch, rgb.data(), alpha.data(), owner.data()).ok());
    for (int64_t y = 0; y + 1 < h; ++y) {
      for (int64_t x = 0; x + 1 < w; ++x) {
        const size_t p = static_cast<size_t>(y * w + x);
        if (owner[p] < 0) continue;
        const bool right = owner[p + 1] >= 0 && owner[p + 1] != owner[p];
        const bool down = owner[p + w] >= 0 && owner[p + w] != owner[p];
        if (!right && !down) continue;
        ++seam[pass];
        on_crack[pass] += crack(x, y);
      }
    }
  }
  std::printf("seam pixels on cracks: nearest-feature %lld of %lld (%.2f%%), graph cut %lld of "
              "%lld (%.2f%%)\n",
              static_cast<long long>(on_crack[0]), static_cast<long long>(seam[0]),
              100.0 * on_crack[0] / seam[0], static_cast<long long>(on_crack[1]),
              static_cast<long long>(seam[1]), 100.0 * on_crack[1] / seam[1]);
  EXPECT_LT(on_crack[1], on_crack[0]);
}

TEST_F(TileRendererTest, OwnersPartitionTheCoveredPixels) {
  const auto warper = Warper(true);
  const ReferenceBlender reference;
  const SeamLabels labels = GraphCutLabels(8, nullptr);
  for (const SeamLabels* seams : {static_cast<const SeamLabels*>(nullptr), &labels}) {
  SCOPED_TRACE(seams == nullptr ? "nearest-feature seams" : "graph-cut seams");
  const TileRenderer renderer(index_, warper.get(), &reference, seams);
  const int64_t w = alignment_->canvas.width, h = alignment_->canvas.height;
  std::vector<ImageMapping> maps;
  for (const AlignedImage& im : alignment_->images) {
    maps.emplace_back(survey_->cameras[im.camera], im.canvas_from_image);
  }
  TileRenderer::Scratch scratch;
  int64_t covered = 0;
  for (int64_t y0 = 0; y0 < h; y0 += 300) {
    for (int64_t x0 = 0; x0 < w; x0 += 300) {
      const PixelRect tile{x0, y0, std::min<int64_t>(300, w - x0), std::min<int64_t>(300, h - y0)};
      std::vector<float> rgb(static_cast<size_t>(tile.pixel_count()) * 3);
      std::vector<float> alpha(static_cast<size_t>(tile.pixel_count()));
      std::vector<int32_t> owner(static_cast<size_t>(tile.pixel_count()));
      ASSERT_TRUE(
          renderer.RenderLinear(tile, &scratch, rgb.data(), alpha.data(), owner.data()).ok());
      for (int64_t j = 0; j < tile.height; ++j) {
        for (int64_t i = 0; i < tile.width; ++i) {
          const size_t k = static_cast<size_t>(j * tile.width + i);
          int valid = 0;
          for (const ImageMapping& m : maps) {
            double px, py;
            valid +=
                m.ToImage(double(tile.x + i), double(tile.y + j), &px, &py) && m.InFrame(px, py);
          }
          ASSERT_EQ(alpha[k] > 0, valid > 0) << "pixel " << tile.x + i << "," << tile.y + j;
          ASSERT_EQ(owner[k] >= 0, valid > 0) << "pixel " << tile.x + i << "," << tile.y + j;
          if (owner[k] < 0) continue;
          ++covered;
          double px, py;
          const ImageMapping& m = maps[static_cast<size_t>(owner[k])];
          ASSERT_TRUE(m.ToImage(double(tile.x + i), double(tile.y + j), &px, &py) &&
                      m.InFrame(px, py))
              << "owner " << owner[k] << " has no sample at " << tile.x + i << "," << tile.y + j;
        }
      }
    }
  }
  EXPECT_GT(covered, w * h / 2);
  }
}

TEST_F(TileRendererTest, TheCanvasMatchesTheTrueTexture) {
  const ReferenceBlender reference;
  const auto corrected = Warper(true);
  const auto raw = Warper(false);
  const TileRenderer on(index_, corrected.get(), &reference);
  const TileRenderer off(index_, raw.get(), &reference);
  const std::vector<uint8_t> a = RenderCanvas(on, 512, 2);
  const std::vector<uint8_t> b = RenderCanvas(off, 512, 2);
  const Raster8 truth = RenderTrueTexture(*truth_->scene.surface, truth_->canvas,
                                          {0, 0, static_cast<int>(alignment_->canvas.width),
                                           static_cast<int>(alignment_->canvas.height)});
  const double on_fit = Psnr(a, truth, true), off_fit = Psnr(b, truth, true);
  const double on_raw = Psnr(a, truth, false), off_raw = Psnr(b, truth, false);

  // Seam steps: the mean colour jump between horizontal neighbours owned by different
  // images, against the jump between neighbours of the same owner (texture alone).
  const auto steps = [&](const TileRenderer& r) {
    const int64_t w = alignment_->canvas.width, h = alignment_->canvas.height;
    std::vector<float> rgb(static_cast<size_t>(w * h) * 3), alpha(static_cast<size_t>(w * h));
    std::vector<int32_t> owner(static_cast<size_t>(w * h));
    TileRenderer::Scratch scratch;
    EXPECT_TRUE(
        r.RenderLinear({0, 0, w, h}, &scratch, rgb.data(), alpha.data(), owner.data()).ok());
    double across = 0, within = 0;
    int64_t na = 0, nw = 0;
    for (int64_t y = 0; y < h; ++y) {
      for (int64_t x = 0; x + 1 < w; ++x) {
        const size_t p = static_cast<size_t>(y * w + x);
        if (owner[p] < 0 || owner[p + 1] < 0) continue;
        double d = 0;
        for (int c = 0; c < 3; ++c) d += rgb[(p + 1) * 3 + c] - rgb[p * 3 + c];
        if (owner[p] != owner[p + 1]) {
          across += std::abs(d);
          ++na;
        } else {
          within += std::abs(d);
          ++nw;
        }
      }
    }
    return std::pair<double, double>{across / na, within / nw};
  };
  const auto [on_across, on_within] = steps(on);
  const auto [off_across, off_within] = steps(off);
  std::printf(
      "PSNR against the true texture: corrected %.2f dB (%.2f dB after one global gain per "
      "channel), uncorrected %.2f dB (%.2f dB)\n",
      on_raw, on_fit, off_raw, off_fit);
  std::printf("seam step / texture step: corrected %.4f / %.4f, uncorrected %.4f / %.4f\n",
              on_across, on_within, off_across, off_within);
  EXPECT_GT(on_fit, 30.0);
  EXPECT_GT(on_fit, off_fit + 1.0);
  EXPECT_LT(on_across, 0.6 * off_across);
  EXPECT_LT(on_across, 1.5 * on_within);
}

TEST_F(TileRendererTest, ACoarserCanvasIsRenderedFromMipLevels) {
  // The same survey on a canvas of 2.5 times the GSD: canvas pixel x of the fine canvas is
  // x / 2.5 of this one (pixel centres at u_min + x gsd in both).
  Alignment coarse = *alignment_;
  coarse.canvas.gsd_m *= 2.5;
  coarse.canvas.width = (alignment_->canvas.width * 2 + 4) / 5;
  coarse.canvas.height = (alignment_->canvas.height * 2 + 4) / 5;
  Eigen::Matrix3d half = Eigen::Matrix3d::Identity();
  half(0, 0) = half(1, 1) = 0.4;
  for (AlignedImage& im : coarse.images) {
    const Eigen::Matrix3d h = half * im.canvas_from_image;
    im.canvas_from_image = h / h(2, 2);
  }
  const FootprintIndex index = FootprintIndex::Build(coarse, survey_->cameras).value();
  const int64_t w = coarse.canvas.width, h = coarse.canvas.height;
  const Raster8 truth = RenderTrueTexture(*truth_->scene.surface, coarse.canvas,
                                          {0, 0, static_cast<int>(w), static_cast<int>(h)});
  double psnr[2];
  for (bool prefilter : {true, false}) {
    TileWarperOptions o;
    o.mip_prefilter = prefilter;
    const auto warper =
        TileWarper::Create(coarse, survey_->cameras, files_, reader_, photometric_, o).value();
    for (const AlignedImage& im : coarse.images)
      EXPECT_EQ(warper->level(im.index), prefilter ? 1 : 0);
    EXPECT_EQ(warper->prefilter_fallbacks(), 0);
    const ReferenceBlender reference;
    const TileRenderer renderer(&index, warper.get(), &reference);
    std::vector<uint8_t> canvas(static_cast<size_t>(w * h * 4));
    TileRenderer::Scratch scratch;
    ASSERT_TRUE(renderer.RenderRgba8({0, 0, w, h}, &scratch, canvas.data()).ok());
    double se = 0;
    int64_t n = 0;
    for (int64_t p = 0; p < w * h; ++p) {
      if (canvas[static_cast<size_t>(p) * 4 + 3] == 0) continue;
      for (int c = 0; c < 3; ++c) {
        const double e = double(canvas[static_cast<size_t>(p) * 4 + c]) -
                         truth.pixels[static_cast<size_t>(p) * 3 + c];
        se += e * e;
        ++n;
      }
    }
    psnr[prefilter ? 0 : 1] = 10 * std::log10(255.0 * 255.0 / (se / n));
  }
  std::printf(
      "canvas at 2.5x the GSD: PSNR %.2f dB from MIP level 1, %.2f dB point-sampling "
      "level 0\n",
      psnr[0], psnr[1]);
  EXPECT_GT(psnr[0], 30.0);
  EXPECT_GT(psnr[0], psnr[1]);
}

// The renderer resamples only the images that own a pixel of a tile's blend region. Against
// the whole computation (every image touching the region warped, owned or not, and all of
// them given to the blender), the tiles must come out the same to the bit, and on this survey
// some tiles must have left images out, or the test would not test the skipping.
TEST_F(TileRendererTest, ImagesOwningNothingInTheRegionAreLeftOutWithoutChangingABit) {
  const auto warper = Warper(true);
  const MultiBandRegionBlender blender(4);
  const TileRenderer renderer(index_, warper.get(), &blender);
  const SeamOwner seams(index_);
  const int64_t w = alignment_->canvas.width, h = alignment_->canvas.height;
  const int64_t ts = 128;
  TileRenderer::Scratch scratch;
  TileWarper::Scratch warp_scratch;
  SeamOwner::Scratch seam_scratch;
  int tiles_with_images_left_out = 0;
  for (int64_t y0 = 0; y0 < h; y0 += ts) {
    for (int64_t x0 = 0; x0 < w; x0 += ts) {
      const PixelRect tile{x0, y0, std::min(ts, w - x0), std::min(ts, h - y0)};
      std::vector<float> rgb(static_cast<size_t>(tile.pixel_count()) * 3);
      std::vector<float> alpha(static_cast<size_t>(tile.pixel_count()));
      TileRenderStats stats;
      ASSERT_TRUE(
          renderer.RenderLinear(tile, &scratch, rgb.data(), alpha.data(), nullptr, &stats).ok());

      // The whole computation.
      const PixelRect region = renderer.BlendRegion(tile);
      std::vector<int> touching, images;
      index_->Query(region, &touching);
      std::vector<WarpedLayer> layers;
      for (int image : touching) {
        WarpedLayer layer;
        ASSERT_TRUE(warper->Warp(image, region, &warp_scratch, &layer).ok());
        if (layer.valid_count == 0) continue;
        images.push_back(image);
        layers.push_back(std::move(layer));
      }
      std::vector<float> want_rgb(rgb.size(), 0.0f), want_alpha(alpha.size(), 0.0f);
      std::set<int32_t> owners;
      if (!layers.empty()) {
        std::vector<const uint8_t*> valid;
        for (const WarpedLayer& l : layers) valid.push_back(l.valid.data());
        std::vector<int32_t> owner(static_cast<size_t>(region.pixel_count()));
        seams.Assign(region, images, valid, &seam_scratch, owner.data());
        owners.insert(owner.begin(), owner.end());
        owners.erase(-1);
        std::vector<BlendLayer> blend;
        for (size_t l = 0; l < layers.size(); ++l) {
          BlendLayer b;
          b.rgb = layers[l].rgb.data();
          b.valid = layers[l].valid.data();
          b.owner = owner.data();
          b.owner_id = static_cast<int32_t>(l);
          blend.push_back(b);
        }
        const BlendRect out{static_cast<int>(tile.x - region.x),
                            static_cast<int>(tile.y - region.y), static_cast<int>(tile.width),
                            static_cast<int>(tile.height)};
        blender.Blend(region.x, region.y, static_cast<int>(region.width),
                      static_cast<int>(region.height), out, blend, want_rgb.data(),
                      want_alpha.data());
      }
      EXPECT_EQ(stats.layers, static_cast<int>(owners.size()))
          << "tile " << tile.x << "," << tile.y;
      if (stats.layers < static_cast<int>(images.size())) ++tiles_with_images_left_out;
      for (size_t k = 0; k < rgb.size(); ++k) {
        ASSERT_EQ(rgb[k], want_rgb[k]) << "tile " << tile.x << "," << tile.y << " sample " << k;
      }
      for (size_t k = 0; k < alpha.size(); ++k) {
        ASSERT_EQ(alpha[k], want_alpha[k]) << "tile " << tile.x << "," << tile.y << " pixel " << k;
      }
    }
  }
  EXPECT_GT(tiles_with_images_left_out, 0);
}

TEST_F(TileRendererTest, TilesNoImageTouchesAreEmptyAndReadNothing) {
  const auto warper = Warper(true);
  const ReferenceBlender reference;
  const TileRenderer renderer(index_, warper.get(), &reference);
  TileRenderer::Scratch scratch;
  std::vector<uint8_t> rgba(64 * 64 * 4, 77);
  TileRenderStats stats;
  ASSERT_TRUE(renderer.RenderRgba8({-1000, -1000, 64, 64}, &scratch, rgba.data(), 0, &stats).ok());
  EXPECT_EQ(stats.layers, 0);
  for (uint8_t v : rgba) ASSERT_EQ(v, 0);
}

}  // namespace
}  // namespace soffit
