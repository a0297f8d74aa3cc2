// TileWarper: exact reproduction under integer shifts, linear-light interpolation, validity
// by the frame, the photometric division, kernel accuracy, and MIP prefiltering on canvases
// coarser than the image.
#include "engine/render/tile_warper.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "engine/render/srgb_transfer.h"
#include "tools/synth/image_file_writer.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

class TileWarperTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ =
        fs::path(::testing::TempDir()) / ("soffit_tile_warper_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  // An 8-bit RGB PNG whose pixel (x, y) channel c is code(x, y, c).
  static fs::path WritePng(const std::string& name, int w, int h,
                           const std::function<uint8_t(int, int, int)>& code) {
    const fs::path p = dir_ / name;
    auto writer = ImageFileWriter::Open(p, w, h, 3).value();
    std::vector<uint8_t> row(static_cast<size_t>(w) * 3);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        for (int c = 0; c < 3; ++c) row[static_cast<size_t>(x) * 3 + c] = code(x, y, c);
      }
      EXPECT_TRUE(writer->WriteRow(y, row.data()).ok());
    }
    EXPECT_TRUE(writer->Commit().ok());
    return p;
  }

  static Camera PlainCamera(int w, int h) {
    Camera c;
    c.id = "plain";
    c.width = w;
    c.height = h;
    c.fx = c.fy = 500;
    c.cx = 0.5 * (w - 1);
    c.cy = 0.5 * (h - 1);
    return c;
  }

  static Alignment OneImage(const Eigen::Matrix3d& canvas_from_image, int64_t cw, int64_t ch) {
    Alignment a;
    a.canvas.width = cw;
    a.canvas.height = ch;
    AlignedImage im;
    im.placed = true;
    im.path = "image";
    im.canvas_from_image = canvas_from_image;
    a.images.push_back(im);
    return a;
  }

  static Eigen::Matrix3d Translation(double tx, double ty) {
    Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
    h(0, 2) = tx;
    h(1, 2) = ty;
    return h;
  }

  static fs::path dir_;
};

fs::path TileWarperTest::dir_;

uint8_t Pattern(int x, int y, int c) {
  return static_cast<uint8_t>((x * 37 + y * 11 + c * 70) % 256);
}

TEST_F(TileWarperTest, AnIntegerShiftReproducesEveryPixelWithEveryKernel) {
  const int w = 40, h = 30;
  const fs::path file = WritePng("pattern.png", w, h, Pattern);
  const std::vector<Camera> cams = {PlainCamera(w, h)};
  const Alignment a = OneImage(Translation(10, 20), 100, 100);
  ImageReader reader;
  for (Interpolation k :
       {Interpolation::kBilinear, Interpolation::kBicubic, Interpolation::kLanczos3}) {
    TileWarperOptions o;
    o.interpolation = k;
    auto warper = TileWarper::Create(a, cams, {file}, &reader, nullptr, o).value();
    const PixelRect r{5, 15, w + 10, h + 10};
    TileWarper::Scratch scratch;
    WarpedLayer layer;
    ASSERT_TRUE(warper->Warp(0, r, &scratch, &layer).ok());
    EXPECT_EQ(layer.valid_count, int64_t{w} * h) << InterpolationName(k);
    for (int64_t j = 0; j < r.height; ++j) {
      for (int64_t i = 0; i < r.width; ++i) {
        const size_t p = static_cast<size_t>(j * r.width + i);
        const int x = static_cast<int>(r.x + i - 10), y = static_cast<int>(r.y + j - 20);
        const bool inside = x >= 0 && y >= 0 && x < w && y < h;
        ASSERT_EQ(layer.valid[p] != 0, inside) << InterpolationName(k) << " at " << x << "," << y;
        if (!inside) continue;
        for (int c = 0; c < 3; ++c) {
          ASSERT_EQ(LinearToSrgb8(layer.rgb[p * 3 + c]), Pattern(x, y, c))
              << InterpolationName(k) << " pixel " << x << "," << y << " channel " << c;
        }
      }
    }
  }
}

// Validity is Warp's first pass alone: the same mask and count, nothing resampled. A frame
// with lens distortion, rotated, over a rectangle it only partly covers, so the mask has a
// curved border.
TEST_F(TileWarperTest, ValidityGivesWarpsMaskWithoutThePixels) {
  const int w = 60, h = 40;
  const fs::path file = WritePng("validity.png", w, h, Pattern);
  Camera cam = PlainCamera(w, h);
  cam.k1 = -0.2;
  const double a = 0.3;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  rotation << std::cos(a), -std::sin(a), 30, std::sin(a), std::cos(a), 10, 0, 0, 1;
  const Alignment al = OneImage(rotation, 200, 200);
  ImageReader reader;
  auto warper = TileWarper::Create(al, {cam}, {file}, &reader, nullptr, {}).value();
  int64_t total = 0;
  for (const PixelRect& r : {PixelRect{0, 0, 50, 50}, PixelRect{20, 20, 37, 64},
                             PixelRect{-10, 30, 100, 9}, PixelRect{150, 150, 20, 20}}) {
    TileWarper::Scratch scratch;
    WarpedLayer full, mask;
    ASSERT_TRUE(warper->Warp(0, r, &scratch, &full).ok());
    warper->Validity(0, r, &scratch, &mask);
    EXPECT_EQ(mask.valid_count, full.valid_count);
    EXPECT_EQ(mask.valid, full.valid);
    EXPECT_TRUE(mask.rgb.empty());
    total += mask.valid_count;
  }
  EXPECT_GT(total, 0);
}

TEST_F(TileWarperTest, BilinearAveragesInLinearLight) {
  const int w = 20, h = 10;
  // Alternating black and white columns: their mean in linear light is 0.5, i.e. code 188,
  // not the code mean 127.5.
  const fs::path file = WritePng("columns.png", w, h,
                                 [](int x, int, int) -> uint8_t { return x % 2 == 0 ? 0 : 255; });
  const std::vector<Camera> cams = {PlainCamera(w, h)};
  const Alignment a = OneImage(Translation(0.5, 0), 40, 20);
  ImageReader reader;
  auto warper = TileWarper::Create(a, cams, {file}, &reader, nullptr, {}).value();
  const PixelRect r{0, 0, 40, 20};
  TileWarper::Scratch scratch;
  WarpedLayer layer;
  ASSERT_TRUE(warper->Warp(0, r, &scratch, &layer).ok());
  // Canvas x maps to image x - 0.5: columns 1 .. w-1 are between two image columns.
  EXPECT_EQ(layer.valid_count, int64_t{w - 1} * h);
  for (int64_t j = 0; j < h; ++j) {
    for (int64_t i = 1; i < w; ++i) {
      const size_t p = static_cast<size_t>(j * r.width + i);
      ASSERT_TRUE(layer.valid[p]);
      EXPECT_NEAR(layer.rgb[p * 3], 0.5f, 1e-6);
    }
    EXPECT_FALSE(layer.valid[static_cast<size_t>(j * r.width)]);
    EXPECT_FALSE(layer.valid[static_cast<size_t>(j * r.width + w)]);
  }
}

TEST_F(TileWarperTest, GainAndFlatFieldAreDividedOut) {
  const int w = 64, h = 48;
  const fs::path file = WritePng("grey.png", w, h, [](int, int, int) -> uint8_t { return 128; });
  const std::vector<Camera> cams = {PlainCamera(w, h)};
  const Alignment a = OneImage(Eigen::Matrix3d::Identity(), w, h);
  PhotometricModel model = PhotometricModel::Identity(1, 1);
  model.gains[0] = Eigen::Vector3d(2.0, 0.5, 1.25);
  model.cameras[0].log_coeffs = {-0.3, 0.05, 0.0};
  ImageReader reader;
  auto warper = TileWarper::Create(a, cams, {file}, &reader, &model, {}).value();
  TileWarper::Scratch scratch;
  WarpedLayer layer;
  ASSERT_TRUE(warper->Warp(0, {0, 0, w, h}, &scratch, &layer).ok());
  const double grey = SrgbDecode(128 / 255.0);
  for (int y = 0; y < h; y += 7) {
    for (int x = 0; x < w; x += 5) {
      const size_t p = static_cast<size_t>(y * w + x);
      const double v = model.cameras[0].Attenuation(NormalisedRadius2(cams[0], x, y));
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(layer.rgb[p * 3 + c], grey / (model.gains[0][c] * v), 1e-5);
      }
    }
  }
}

TEST_F(TileWarperTest, WiderKernelsInterpolateSmoothTextureMoreAccurately) {
  const int w = 96, h = 8;
  const double period = 8;
  const auto light = [&](double x) { return 0.3 + 0.2 * std::sin(2 * M_PI * x / period); };
  const fs::path file = WritePng("sine.png", w, h, [&](int x, int, int) -> uint8_t {
    return static_cast<uint8_t>(std::lround(255 * SrgbEncode(light(x))));
  });
  const std::vector<Camera> cams = {PlainCamera(w, h)};
  const double shift = 0.37;
  const Alignment a = OneImage(Translation(shift, 0), w, h);
  ImageReader reader;
  double rms[3];
  int n = 0;
  for (Interpolation k :
       {Interpolation::kBilinear, Interpolation::kBicubic, Interpolation::kLanczos3}) {
    TileWarperOptions o;
    o.interpolation = k;
    auto warper = TileWarper::Create(a, cams, {file}, &reader, nullptr, o).value();
    TileWarper::Scratch scratch;
    WarpedLayer layer;
    ASSERT_TRUE(warper->Warp(0, {0, 0, w, h}, &scratch, &layer).ok());
    double sum = 0;
    int count = 0;
    for (int x = 8; x < w - 8; ++x) {
      const size_t p = static_cast<size_t>(3 * w + x);
      ASSERT_TRUE(layer.valid[p]);
      const double e = layer.rgb[p * 3] - light(x - shift);
      sum += e * e;
      ++count;
    }
    rms[n++] = std::sqrt(sum / count);
  }
  std::printf(
      "sine of period 8 px shifted 0.37 px: rms error bilinear %.4f, bicubic %.4f, "
      "lanczos %.4f\n",
      rms[0], rms[1], rms[2]);
  // 8-bit quantisation alone leaves about 0.001.
  EXPECT_GT(rms[0], 0.005) << "bilinear";
  EXPECT_LT(rms[1], 0.5 * rms[0]) << "bicubic vs bilinear";
  EXPECT_LT(rms[2], 0.5 * rms[0]) << "lanczos vs bilinear";
  EXPECT_LT(rms[2], 0.004) << "lanczos";
}

TEST_F(TileWarperTest, CoarseCanvasesSampleAMipLevelAndDoNotAlias) {
  const int w = 512, h = 512;
  // One-pixel black and white stripes: any point sampling of them at a non-integer step
  // beats into dark and bright bands.
  const fs::path file = WritePng("stripes.png", w, h,
                                 [](int x, int, int) -> uint8_t { return x % 2 == 0 ? 0 : 255; });
  const std::vector<Camera> cams = {PlainCamera(w, h)};
  // Canvas 0.3 x the image: pixel centres x_c = 0.3 (x_i + 0.5) - 0.5.
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  s(0, 0) = s(1, 1) = 0.3;
  s(0, 2) = s(1, 2) = 0.3 * 0.5 - 0.5;
  const Alignment a = OneImage(s, 154, 154);
  ImageReaderOptions ro;
  ro.automip = true;
  ImageReader reader(ro);
  double stddev[2];
  for (bool prefilter : {true, false}) {
    TileWarperOptions o;
    o.mip_prefilter = prefilter;
    auto warper = TileWarper::Create(a, cams, {file}, &reader, nullptr, o).value();
    EXPECT_EQ(warper->level(0), prefilter ? 1 : 0);
    EXPECT_EQ(warper->prefilter_fallbacks(), 0);
    TileWarper::Scratch scratch;
    WarpedLayer layer;
    const PixelRect r{10, 10, 130, 130};
    ASSERT_TRUE(warper->Warp(0, r, &scratch, &layer).ok());
    ASSERT_EQ(layer.valid_count, r.pixel_count());
    double sum = 0, sum2 = 0;
    for (int64_t p = 0; p < r.pixel_count(); ++p) {
      const double v = layer.rgb[static_cast<size_t>(p) * 3];
      sum += v;
      sum2 += v * v;
    }
    const double mean = sum / r.pixel_count();
    stddev[prefilter ? 0 : 1] = std::sqrt(std::max(0.0, sum2 / r.pixel_count() - mean * mean));
  }
  EXPECT_LT(stddev[0], 0.02) << "prefiltered";
  EXPECT_GT(stddev[1], 0.15) << "point-sampled level 0 should alias";
}

TEST_F(TileWarperTest, AFileOfTheWrongSizeIsReportedByName) {
  const fs::path file = WritePng("small.png", 16, 16, Pattern);
  const std::vector<Camera> cams = {PlainCamera(32, 16)};
  const Alignment a = OneImage(Eigen::Matrix3d::Identity(), 32, 16);
  ImageReader reader;
  const auto r = TileWarper::Create(a, cams, {file}, &reader, nullptr, {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("small.png"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("32x16"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace soffit
