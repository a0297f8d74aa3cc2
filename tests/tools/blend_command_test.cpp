// `soffit blend` as a Hugin user meets it: nona-style layers in, one seamless image out.
#include <OpenImageIO/imageio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "tests/support/cli.h"

namespace soffit {
namespace {

using soffit::testing::RunSoffit;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

// The surface every layer shows, in [0, 1], by canvas position.
float Surface(int64_t x, int64_t y, int c) {
  return 0.5f + 0.25f * std::sin(0.031f * x + 0.9f * c) * std::cos(0.023f * y) +
         0.12f * std::sin(0.19f * x - 0.13f * y + c);
}

struct LayerSpec {
  int64_t x = 0, y = 0, w = 0, h = 0;
  int bits = 8;
  float gain = 1.0f;
  // nona's way: positions in inches at 150 dpi, the canvas in PIXAR_IMAGEFULL*, associated
  // alpha, LZW strips. Otherwise: 1 pixel per unit, unassociated alpha, no canvas tags.
  bool nona = true;
  int64_t canvas_w = 0, canvas_h = 0;
  bool alpha = true;
  bool position = true;
  // Colour by canvas position (default: the surface times the gain) and footprint.
  std::function<float(int64_t, int64_t, int)> colour;
  std::function<bool(int64_t, int64_t)> inside;
};

void WriteLayer(const fs::path& path, const LayerSpec& s) {
  TIFF* tif = TIFFOpen(path.c_str(), "w");
  ASSERT_NE(tif, nullptr) << path;
  const int spp = s.alpha ? 4 : 3;
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, uint32_t(s.w));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, uint32_t(s.h));
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, uint16_t(spp));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, uint16_t(s.bits));
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, s.nona ? COMPRESSION_LZW : COMPRESSION_NONE);
  TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, uint32_t(s.nona ? 1 : 64));
  if (s.alpha) {
    const uint16_t extra = s.nona ? EXTRASAMPLE_ASSOCALPHA : EXTRASAMPLE_UNASSALPHA;
    TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, uint16_t(1), &extra);
  }
  const float res = s.nona ? 150.0f : 1.0f;
  TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, s.nona ? RESUNIT_INCH : RESUNIT_NONE);
  TIFFSetField(tif, TIFFTAG_XRESOLUTION, res);
  TIFFSetField(tif, TIFFTAG_YRESOLUTION, res);
  if (s.position) {
    TIFFSetField(tif, TIFFTAG_XPOSITION, float(double(s.x) / res));
    TIFFSetField(tif, TIFFTAG_YPOSITION, float(double(s.y) / res));
  }
  if (s.canvas_w > 0) {
    TIFFSetField(tif, TIFFTAG_PIXAR_IMAGEFULLWIDTH, uint32_t(s.canvas_w));
    TIFFSetField(tif, TIFFTAG_PIXAR_IMAGEFULLLENGTH, uint32_t(s.canvas_h));
  }
  const double max = s.bits == 16 ? 65535.0 : 255.0;
  std::vector<uint8_t> row8(size_t(s.w) * spp);
  std::vector<uint16_t> row16(size_t(s.w) * spp);
  for (int64_t j = 0; j < s.h; ++j) {
    for (int64_t i = 0; i < s.w; ++i) {
      const int64_t cx = s.x + i, cy = s.y + j;
      const bool in = !s.inside || s.inside(cx, cy);
      for (int c = 0; c < spp; ++c) {
        double v =
            c == 3 ? (in ? 1.0 : 0.0)
                   : (in ? std::clamp(s.colour ? s.colour(cx, cy, c) : Surface(cx, cy, c) * s.gain,
                                      0.0f, 1.0f)
                         : 0.0);
        row8[size_t(i) * spp + c] = uint8_t(std::lround(v * 255.0));
        row16[size_t(i) * spp + c] = uint16_t(std::lround(v * max));
      }
    }
    void* row = s.bits == 16 ? static_cast<void*>(row16.data()) : row8.data();
    ASSERT_EQ(TIFFWriteScanline(tif, row, uint32_t(j), 0), 1);
  }
  TIFFClose(tif);
}

struct Image {
  int w = 0, h = 0, channels = 0;
  std::vector<float> px;  // level 0, in [0, 1]
  float at(int x, int y, int c) const { return px[(size_t(y) * w + x) * channels + c]; }
};

Image ReadImage(const fs::path& path, int subimage = 0) {
  Image im;
  auto in = OIIO::ImageInput::open(path.string());
  if (!in || !in->seek_subimage(subimage, 0)) return im;
  const OIIO::ImageSpec& spec = in->spec();
  im.w = spec.width;
  im.h = spec.height;
  im.channels = spec.nchannels;
  im.px.resize(size_t(im.w) * im.h * im.channels);
  in->read_image(subimage, 0, 0, im.channels, OIIO::TypeDesc::FLOAT, im.px.data());
  return im;
}

class BlendCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / "soffit_blend_command_test";
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  // Three overlapping layers on a 960 x 640 canvas whose right and bottom margins no layer
  // covers; L-shaped union, ragged (disc-cut) footprint on the last layer.
  std::string ThreeLayers(bool nona, int bits, const float gains[3]) {
    std::vector<LayerSpec> specs(3);
    specs[0].x = 0, specs[0].y = 0, specs[0].w = 520, specs[0].h = 600;
    specs[1].x = 380, specs[1].y = 0, specs[1].w = 520, specs[1].h = 340;
    specs[2].x = 380, specs[2].y = 250, specs[2].w = 520, specs[2].h = 350;
    specs[2].inside = [](int64_t x, int64_t y) { return std::hypot(x - 640.0, y - 425.0) < 250; };
    std::string args;
    for (int k = 0; k < 3; ++k) {
      specs[k].nona = nona;
      specs[k].bits = bits;
      specs[k].gain = gains[k];
      if (nona) specs[k].canvas_w = 960, specs[k].canvas_h = 640;
      const fs::path p = dir_ / ("layer" + std::to_string(k) + ".tif");
      WriteLayer(p, specs[k]);
      args += " " + p.string();
    }
    return args;
  }
  static bool Covered(int x, int y) {
    return (x < 520 && y < 600) || (x >= 380 && x < 900 && y < 340) ||
           (x >= 380 && x < 900 && y >= 250 && y < 600 && std::hypot(x - 640.0, y - 425.0) < 250);
  }

  fs::path dir_;
};

TEST_F(BlendCommandTest, NonaLayersLandAtTheirOffsets) {
  const float gains[3] = {1, 1, 1};
  const std::string layers = ThreeLayers(true, 8, gains);
  const auto r = RunSoffit("blend" + layers + " -o " + (dir_ / "out.tif").string() +
                           " --threads 2 --compression none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("3 layers onto 960 x 640 px"));
  const Image im = ReadImage(dir_ / "out.tif");
  ASSERT_EQ(im.w, 960);  // the canvas from PIXAR_IMAGEFULLWIDTH, not the union (900)
  ASSERT_EQ(im.h, 640);
  ASSERT_EQ(im.channels, 4);
  // Every layer shows the same surface, so wherever the seams fall the blend is the surface;
  // a layer placed one pixel off would differ by about 8 levels on average on this texture.
  // Where a seam runs into the union's edge, each layer's coarse bands are extrapolated from
  // one side only, so a few pixels there may be off by more than rounding.
  int64_t covered_pixels = 0, off = 0;
  double worst = 0;
  for (int y = 0; y < im.h; ++y) {
    for (int x = 0; x < im.w; ++x) {
      const bool covered = Covered(x, y);
      ASSERT_EQ(im.at(x, y, 3), covered ? 1.0f : 0.0f) << x << "," << y;
      if (!covered) continue;
      ++covered_pixels;
      double e = 0;
      for (int c = 0; c < 3; ++c) {
        const float want = std::round(std::clamp(Surface(x, y, c), 0.0f, 1.0f) * 255) / 255;
        e = std::max(e, double(std::fabs(im.at(x, y, c) - want)) * 255);
      }
      worst = std::max(worst, e);
      if (e > 1.01) ++off;
    }
  }
  EXPECT_LT(off, covered_pixels / 100);
  EXPECT_LE(worst, 20);
  // Deep inside each layer's own part the layer comes through exactly.
  for (const auto& [x, y] : {std::pair{100, 100}, {850, 60}, {640, 500}, {300, 580}}) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(im.at(x, y, c) * 255, std::round(Surface(x, y, c) * 255), 0.01) << x << "," << y;
    }
  }
}

TEST_F(BlendCommandTest, ConstantLayersBlendWithoutVisibleSeams) {
  const float colours[3][3] = {{0.30f, 0.40f, 0.50f}, {0.55f, 0.45f, 0.35f}, {0.40f, 0.60f, 0.40f}};
  std::string args;
  const int64_t xs[3] = {0, 380, 380}, ys[3] = {0, 0, 250}, hs[3] = {600, 340, 350};
  for (int k = 0; k < 3; ++k) {
    LayerSpec s;
    s.x = xs[k], s.y = ys[k], s.w = 520, s.h = hs[k];
    s.canvas_w = 900, s.canvas_h = 600;
    const float* col = colours[k];
    s.colour = [col](int64_t, int64_t, int c) { return col[c]; };
    const fs::path p = dir_ / ("flat" + std::to_string(k) + ".tif");
    WriteLayer(p, s);
    args += " " + p.string();
  }
  const auto r = RunSoffit("blend" + args + " -o " + (dir_ / "out").string() +
                           " --flat --compression deflate --bands 6");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Image im = ReadImage(dir_ / "out.tif");
  ASSERT_EQ(im.w, 900);
  // A hard seam would jump 0.25 (64 levels) in one pixel; blended, neighbours differ by a few
  // levels at most, and nothing leaves the inputs' range.
  double step = 0;
  for (int y = 0; y < im.h; ++y) {
    for (int x = 0; x < im.w; ++x) {
      if (im.at(x, y, 3) == 0) continue;
      for (int c = 0; c < 3; ++c) {
        float lo = 1, hi = 0;
        for (const auto& col : colours) lo = std::min(lo, col[c]), hi = std::max(hi, col[c]);
        ASSERT_GE(im.at(x, y, c), lo - 0.5f / 255) << x << "," << y;
        ASSERT_LE(im.at(x, y, c), hi + 0.5f / 255) << x << "," << y;
        if (x > 0 && im.at(x - 1, y, 3) > 0) {
          step = std::max(step, double(std::fabs(im.at(x, y, c) - im.at(x - 1, y, c))));
        }
        if (y > 0 && im.at(x, y - 1, 3) > 0) {
          step = std::max(step, double(std::fabs(im.at(x, y, c) - im.at(x, y - 1, c))));
        }
      }
    }
  }
  EXPECT_LE(step * 255, 4.01);
}

TEST_F(BlendCommandTest, OutputDoesNotDependOnTileSizeOrThreads) {
  const float gains[3] = {1.0f, 0.8f, 1.15f};
  const std::string layers = ThreeLayers(false, 8, gains);
  const auto a = RunSoffit("blend" + layers + " -o " + (dir_ / "a.tif").string() +
                           " --bands 5 --blend-tile 256 --tile-size 256 --threads 1 "
                           "--compression deflate");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const auto b = RunSoffit("blend" + layers + " -o " + (dir_ / "b.tif").string() +
                           " --bands 5 --blend-tile 512 --tile-size 512 --threads 2 "
                           "--compression deflate");
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const Image ia = ReadImage(dir_ / "a.tif"), ib = ReadImage(dir_ / "b.tif");
  ASSERT_EQ(ia.w, 900);  // no canvas tags: the union of the layers
  ASSERT_EQ(ia.h, 600);
  ASSERT_EQ(ia.px.size(), ib.px.size());
  double worst = 0;
  for (size_t i = 0; i < ia.px.size(); ++i) {
    worst = std::max(worst, double(std::fabs(ia.px[i] - ib.px[i])));
  }
  EXPECT_LE(worst * 255, 1.01);
  // And the gains really were blended: at the first seam the result lies between the layers.
  EXPECT_NE(ia.at(450, 100, 1), ia.at(100, 100, 1));
}

// Stripes of the canvas (--blend-stripe; by default as wide as an eighth of --memory allows)
// change where the layers' windows are cut, not the image: the same samples with 4 stripes as
// with 1, nona's LZW layers (decoded whole, per stripe) and uncompressed ones (read in part)
// alike, in one and two stages, flat and pyramidal (whose reductions wait at the stripes'
// edges), while the windows hold less.
TEST_F(BlendCommandTest, StripesGiveTheSameImage) {
  const float gains[3] = {1.0f, 0.8f, 1.15f};
  const auto windows_bytes = [](const std::string& out) {
    const size_t at = out.find("layer windows ");
    if (at == std::string::npos) return -1.0;
    size_t used = 0;
    const double v = std::stod(out.substr(at + 14), &used);
    const std::string unit = out.substr(at + 14 + used + 1, 3);
    return v * (unit == "MiB" ? 1 << 20 : unit == "KiB" ? 1 << 10 : 1);
  };
  for (const bool nona : {true, false}) {
    const std::string layers = ThreeLayers(nona, 8, gains);
    for (const int bands : {3, 6}) {
      SCOPED_TRACE(std::string(nona ? "LZW" : "uncompressed") + ", " + std::to_string(bands) +
                   " bands");
      const bool flat = bands == 3;
      const std::string common = std::string(flat ? " --flat" : "") +
                                 " --compression none --threads 2 --bands " + std::to_string(bands);
      const auto one = RunSoffit("blend" + layers + " -o " + (dir_ / "one.tif").string() + common);
      ASSERT_EQ(one.exit_code, 0) << one.err;
      EXPECT_THAT(one.out, HasSubstr("in 1 stripe of "));
      const auto four = RunSoffit("blend" + layers + " -o " + (dir_ / "four.tif").string() +
                                  common + " --blend-stripe 256");
      ASSERT_EQ(four.exit_code, 0) << four.err;
      EXPECT_THAT(four.out, HasSubstr("in 4 stripes of 256 px"));
      for (int level = 0; level < (flat ? 1 : 3); ++level) {
        const Image a = ReadImage(dir_ / "one.tif", level), b = ReadImage(dir_ / "four.tif", level);
        ASSERT_FALSE(a.px.empty()) << "level " << level;
        EXPECT_TRUE(a.px == b.px) << "stripes changed level " << level;
      }
      EXPECT_GT(windows_bytes(four.out), 0);
      EXPECT_LT(windows_bytes(four.out), 0.7 * windows_bytes(one.out)) << one.out << four.out;
    }
  }
}

// The blocks of 64 pixels whose every pixel within the aligned halo has one owner take that
// layer's pixels plus the coarse correction instead of the pyramids; --blend-all blends them
// all. Both give the same image to one grey level, at 8 and 16 bits, in one and two stages.
TEST_F(BlendCommandTest, SingleOwnerBlocksMatchTheFullBlend) {
  const float gains[3] = {1.0f, 0.8f, 1.15f};
  for (const int bits : {8, 16}) {
    const std::string layers = ThreeLayers(true, bits, gains);
    for (const int bands : {3, 6}) {  // 3: one stage (= --tile-bands); 6: two stages
      SCOPED_TRACE(std::to_string(bits) + " bits, " + std::to_string(bands) + " bands");
      const std::string common =
          " --flat --compression none --threads 2 --bands " + std::to_string(bands);
      const auto fast =
          RunSoffit("blend" + layers + " -o " + (dir_ / "fast.tif").string() + common);
      ASSERT_EQ(fast.exit_code, 0) << fast.err;
      const auto full = RunSoffit("blend" + layers + " -o " + (dir_ / "full.tif").string() +
                                  common + " --blend-all");
      ASSERT_EQ(full.exit_code, 0) << full.err;
      // The summary's block counts: both kinds occur (on this small canvas seams and the
      // union's edge reach about half the blocks), and --blend-all takes no shortcut.
      const auto counts = [](const std::string& out, long long* alone, long long* blended) {
        const size_t at = out.find("blocks ");
        ASSERT_NE(at, std::string::npos) << out;
        long long total = 0;
        int px = 0;
        ASSERT_EQ(std::sscanf(out.c_str() + at,
                              "blocks %lld of %d px: %lld single-owner (layer + coarse "
                              "correction), %lld blended",
                              &total, &px, alone, blended),
                  4)
            << out;
      };
      long long alone = 0, blended = 0;
      counts(fast.out, &alone, &blended);
      EXPECT_GT(alone, 20);
      EXPECT_GT(blended, 20);
      counts(full.out, &alone, &blended);
      EXPECT_EQ(alone, 0);
      const Image a = ReadImage(dir_ / "fast.tif"), b = ReadImage(dir_ / "full.tif");
      ASSERT_EQ(a.px.size(), b.px.size());
      ASSERT_FALSE(a.px.empty());
      const double level = bits == 16 ? 65535.0 : 255.0;
      double worst = 0;
      size_t differ = 0;
      for (size_t i = 0; i < a.px.size(); ++i) {
        const double d = std::fabs(double(a.px[i]) - b.px[i]) * level;
        worst = std::max(worst, d);
        differ += d > 0.5 ? 1 : 0;
      }
      EXPECT_LE(worst, 1.01);
      EXPECT_LT(differ, a.px.size() / 1000);  // float rounding, not a different method
    }
  }
}

TEST_F(BlendCommandTest, SixteenBitLayersGiveSixteenBitOutput) {
  const float gains[3] = {1, 1, 1};
  const std::string layers = ThreeLayers(true, 16, gains);
  const auto r = RunSoffit("blend" + layers + " -o " + (dir_ / "out.tif").string() +
                           " --flat --compression zstd");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto in = OIIO::ImageInput::open((dir_ / "out.tif").string());
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().format, OIIO::TypeDesc::UINT16);
  EXPECT_EQ(in->spec().get_int_attribute("tiff:subfiletype", 0), 0);
  EXPECT_FALSE(in->seek_subimage(1, 0)) << "--flat wrote more than one level";
}

// The least budget `soffit blend ARGS` asks for when refused at 16 MiB, in MiB.
double LeastBudgetMib(const std::string& args) {
  const auto refused = RunSoffit("blend" + args + " --memory 16MiB");
  EXPECT_EQ(refused.exit_code, 2) << refused.err;
  const size_t at = refused.err.find("give at least ");
  if (at == std::string::npos) {
    ADD_FAILURE() << refused.err;
    return 0;
  }
  EXPECT_THAT(refused.err.substr(at + 14), ::testing::MatchesRegex("[0-9.]+ MiB .*\n"));
  return std::stod(refused.err.substr(at + 14));
}

// Runs `soffit blend ARGS` at `budget_mib` and returns its peak RSS in MiB (the summary's).
double PeakAtBudgetMib(const std::string& args, int budget_mib, std::string* out = nullptr) {
  const auto r = RunSoffit("blend" + args + " --memory " + std::to_string(budget_mib) + "MiB");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (out != nullptr) *out = r.out;
  const size_t peak = r.out.find("peak RSS ");
  if (peak == std::string::npos) {
    ADD_FAILURE() << r.out;
    return 0;
  }
  EXPECT_THAT(r.out.substr(peak + 9, 12), ::testing::MatchesRegex("[0-9.]+ MiB.*"));
  return std::stod(r.out.substr(peak + 9));
}

// TIFF layers never load the codec module, so the plan sets aside soffit's own fixed cost,
// not OpenImageIO's (tools/memory_plan.h): the smallest budget the blend accepts is far below
// what it was (about 280 MiB on the bench sets), and the run stays under it.
TEST_F(BlendCommandTest, AtTheSmallestBudgetItTakesThePeakStaysUnderIt) {
  const float gains[3] = {1, 1, 1};
  const std::string args =
      ThreeLayers(true, 8, gains) + " -o " + (dir_ / "out.tif").string() + " --threads 2 --bands 8";
  const double least_mib = LeastBudgetMib(args);
  EXPECT_LT(least_mib, 160);
  const int budget_mib = static_cast<int>(std::ceil(least_mib));
  const double peak_mib = PeakAtBudgetMib(args, budget_mib);
  std::printf("blend: least budget %.1f MiB, peak RSS there %.1f MiB\n", least_mib, peak_mib);
  EXPECT_LT(peak_mib, budget_mib);
}

// A long strip: a row of tiles meets every layer, so in one stripe the layers' windows hold a
// band of each. At the least budget it takes, the blend goes down in narrower stripes, needs
// less than it would in one, and stays under it.
TEST_F(BlendCommandTest, ALongStripRunsInStripesUnderASmallBudget) {
  std::string layers;
  for (int k = 0; k < 12; ++k) {
    LayerSpec spec;
    spec.x = 600 * k, spec.y = 0, spec.w = 800, spec.h = 600;
    spec.gain = 1.0f + 0.03f * (k % 3);
    const fs::path p = dir_ / ("strip" + std::to_string(k) + ".tif");
    WriteLayer(p, spec);
    layers += " " + p.string();
  }
  const std::string args =
      layers + " -o " + (dir_ / "out.tif").string() + " --threads 2 --bands 6 --flat";
  const double least_mib = LeastBudgetMib(args);
  const double one_stripe_mib = LeastBudgetMib(args + " --blend-stripe 100000");
  EXPECT_LT(least_mib + 4, one_stripe_mib);
  const int budget_mib = static_cast<int>(std::ceil(least_mib));
  std::string out;
  const double peak_mib = PeakAtBudgetMib(args, budget_mib, &out);
  EXPECT_THAT(out, ::testing::ContainsRegex("in [0-9]+ stripes of "));
  std::printf("blend: long strip: least budget %.1f MiB (%.1f in one stripe), peak RSS %.1f\n",
              least_mib, one_stripe_mib, peak_mib);
  EXPECT_LT(peak_mib, budget_mib);
}

TEST_F(BlendCommandTest, ALayerWithoutAlphaIsAClearError) {
  LayerSpec s;
  s.w = 64, s.h = 64, s.alpha = false;
  const fs::path p = dir_ / "rgb.tif";
  WriteLayer(p, s);
  const auto r = RunSoffit("blend " + p.string() + " -o " + (dir_ / "out.tif").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr(p.string() + ": EXTRASAMPLES: no alpha channel"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out.tif"));
}

TEST_F(BlendCommandTest, ALayerWithoutPositionIsAClearError) {
  LayerSpec s;
  s.w = 64, s.h = 64, s.position = false;
  const fs::path p = dir_ / "nopos.tif";
  WriteLayer(p, s);
  const auto r = RunSoffit("blend " + p.string() + " -o " + (dir_ / "out.tif").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr(p.string() + ": XPOSITION: missing"));
  const auto missing =
      RunSoffit("blend " + (dir_ / "nope.tif").string() + " -o " + (dir_ / "out.tif").string());
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.err, HasSubstr("nope.tif: no such file"));
}

}  // namespace
}  // namespace soffit
