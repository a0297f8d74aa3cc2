// The codec module (io/codecs.h): its calls, and that soffit loads it only when a command
// needs OpenImageIO or OpenCV's decoders.
#include "io/codecs.h"

#include <OpenImageIO/imageio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <tiffio.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tests/support/cli.h"

namespace soffit {
namespace {

using soffit::testing::RunSoffit;
using ::testing::HasSubstr;
using ::testing::Not;
namespace fs = std::filesystem;

class CodecsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / "soffit_codecs_test";
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  // The libraries a soffit run loaded, as the dynamic loader lists them (LD_DEBUG=libs goes to
  // stderr, with the run's own errors).
  static soffit::testing::CliResult RunListingLibraries(const std::string& args) {
    ::setenv("LD_DEBUG", "libs", 1);
    soffit::testing::CliResult r = RunSoffit(args);
    ::unsetenv("LD_DEBUG");
    return r;
  }

  fs::path dir_;
};

// A 7 x 5 RGB gradient, rows of 21 bytes.
std::vector<uint8_t> Gradient() {
  std::vector<uint8_t> px(7 * 5 * 3);
  for (size_t i = 0; i < px.size(); ++i) px[i] = static_cast<uint8_t>(i * 7 % 256);
  return px;
}

TEST_F(CodecsTest, APngWrittenRowByRowReadsBackTheSame) {
  Result<const CodecTable*> codecs = Codecs();
  ASSERT_TRUE(codecs.ok()) << codecs.status().message();
  const fs::path file = dir_ / "g.png";
  const std::vector<uint8_t> px = Gradient();
  {
    Result<std::unique_ptr<ScanlineEncoder>> enc =
        (*codecs)->create_encoder(file, "png", 7, 5, 3, 90);
    ASSERT_TRUE(enc.ok()) << enc.status().message();
    for (int y = 0; y < 5; ++y) ASSERT_TRUE((*enc)->WriteRow(y, px.data() + y * 21).ok());
    ASSERT_TRUE((*enc)->Close().ok());
  }
  Result<ImageHeader> header = (*codecs)->read_header(file);
  ASSERT_TRUE(header.ok()) << header.status().message();
  EXPECT_EQ(header->width, 7);
  EXPECT_EQ(header->height, 5);
  EXPECT_EQ(header->channels, 3);
  EXPECT_EQ(header->format, "png");
  Result<Pixels8> back = (*codecs)->read_pixels8(file);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->data, px);
  // OpenCV's grey (Rec. 601 luma, rounded) of the same file.
  Result<Pixels8> grey = (*codecs)->read_grey(file);
  ASSERT_TRUE(grey.ok()) << grey.status().message();
  ASSERT_EQ(grey->channels, 1);
  ASSERT_EQ(grey->data.size(), 35u);
  for (size_t i = 0; i < 35; ++i) {
    const double y = 0.299 * px[3 * i] + 0.587 * px[3 * i + 1] + 0.114 * px[3 * i + 2];
    EXPECT_NEAR(grey->data[i], y, 1.0) << i;
  }
}

TEST_F(CodecsTest, AFileThatIsNoImageIsAnErrorNamingIt) {
  Result<const CodecTable*> codecs = Codecs();
  ASSERT_TRUE(codecs.ok()) << codecs.status().message();
  const fs::path file = dir_ / "notes.jpg";
  std::ofstream(file) << "not a picture\n";
  Result<ImageHeader> header = (*codecs)->read_header(file);
  ASSERT_FALSE(header.ok());
  EXPECT_THAT(header.status().message(), HasSubstr(file.string() + ": cannot read image"));
  Result<Pixels8> grey = (*codecs)->read_grey(file);
  ASSERT_FALSE(grey.ok());
  EXPECT_THAT(grey.status().message(), HasSubstr(file.string() + ": cannot read image"));
}

// A 64 x 48 RGBA layer at (10, 20), unassociated alpha, strips: what libtiff reads by rows.
void WriteLayer(const fs::path& path) {
  TIFF* tif = TIFFOpen(path.c_str(), "w");
  ASSERT_NE(tif, nullptr);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 64);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 48);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 4);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  const uint16_t extra[1] = {EXTRASAMPLE_UNASSALPHA};
  TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, 1, extra);
  TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, RESUNIT_INCH);
  TIFFSetField(tif, TIFFTAG_XRESOLUTION, 1.0f);
  TIFFSetField(tif, TIFFTAG_YRESOLUTION, 1.0f);
  TIFFSetField(tif, TIFFTAG_XPOSITION, 10.0f);
  TIFFSetField(tif, TIFFTAG_YPOSITION, 20.0f);
  TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 16);
  std::vector<uint8_t> row(64 * 4);
  for (uint32_t y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      row[x * 4 + 0] = static_cast<uint8_t>(x * 4);
      row[x * 4 + 1] = static_cast<uint8_t>(y * 5);
      row[x * 4 + 2] = 128;
      row[x * 4 + 3] = 255;
    }
    ASSERT_EQ(TIFFWriteScanline(tif, row.data(), y, 0), 1);
  }
  TIFFClose(tif);
}

TEST_F(CodecsTest, BlendingTiffLayersNeverLoadsTheCodecModule) {
  const fs::path a = dir_ / "a.tif", out = dir_ / "out.tif";
  WriteLayer(a);
  const auto version = RunListingLibraries("--version");
  ASSERT_EQ(version.exit_code, 0) << version.err;
  // The listing is there (a loader that ignores LD_DEBUG would pass the checks below).
  ASSERT_THAT(version.err, HasSubstr("libtiff.so"));
  EXPECT_THAT(version.err, Not(HasSubstr("libsoffit_codecs")));
  EXPECT_THAT(version.err, Not(HasSubstr("libOpenImageIO")));
  const auto blend = RunListingLibraries("blend " + a.string() + " -o " + out.string() +
                                         " --compression none --threads 1");
  ASSERT_EQ(blend.exit_code, 0) << blend.err;
  EXPECT_TRUE(fs::exists(out));
  EXPECT_THAT(blend.err, Not(HasSubstr("libsoffit_codecs")));
  EXPECT_THAT(blend.err, Not(HasSubstr("libOpenImageIO")));
  EXPECT_THAT(blend.err, Not(HasSubstr("libopencv_imgcodecs")));
}

TEST_F(CodecsTest, APyramidOfATiledTiffNeverLoadsTheCodecModule) {
  // 600 x 400 RGB in 256-pixel tiles: what soffit pyramid decodes with libtiff alone.
  const fs::path in = dir_ / "tiled.tif", out = dir_ / "tiled_pyramid";
  {
    TIFF* tif = TIFFOpen(in.c_str(), "w");
    ASSERT_NE(tif, nullptr);
    TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 600);
    TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 400);
    TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3);
    TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
    TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
    TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(tif, TIFFTAG_TILEWIDTH, 256);
    TIFFSetField(tif, TIFFTAG_TILELENGTH, 256);
    std::vector<uint8_t> tile(256 * 256 * 3);
    for (uint32_t ty = 0; ty < 400; ty += 256) {
      for (uint32_t tx = 0; tx < 600; tx += 256) {
        for (size_t i = 0; i < tile.size(); ++i) tile[i] = static_cast<uint8_t>(i + tx + ty);
        ASSERT_GE(TIFFWriteTile(tif, tile.data(), tx, ty, 0, 0), 0);
      }
    }
    TIFFClose(tif);
  }
  const auto r = RunListingLibraries("pyramid " + in.string() + " -o " + out.string() +
                                     " --format tiff --compression none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_THAT(r.err, HasSubstr("libtiff.so"));
  EXPECT_THAT(r.err, Not(HasSubstr("libsoffit_codecs")));
  EXPECT_THAT(r.err, Not(HasSubstr("libOpenImageIO")));
  // The pixels are the input's (OpenImageIO, in this test's own process, reads both).
  auto a = OIIO::ImageInput::open(in.string());
  auto b = OIIO::ImageInput::open(out.string() + ".tif");
  ASSERT_TRUE(a && b);
  ASSERT_EQ(b->spec().width, 600);
  ASSERT_EQ(b->spec().height, 400);
  std::vector<uint8_t> pa(600 * 400 * 3), pb(600 * 400 * 3);
  ASSERT_TRUE(a->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, pa.data()));
  ASSERT_TRUE(b->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, pb.data()));
  EXPECT_EQ(pa, pb);
}

TEST_F(CodecsTest, APngInputLoadsItAndIsRead) {
  // A format only OpenImageIO reads here: the module comes in, and does the reading.
  const fs::path in = dir_ / "g.png", out = dir_ / "g_pyramid";
  {
    auto o = OIIO::ImageOutput::create("png");
    ASSERT_TRUE(o);
    ASSERT_TRUE(o->open(in.string(), OIIO::ImageSpec(7, 5, 3, OIIO::TypeDesc::UINT8)));
    const std::vector<uint8_t> px = Gradient();
    ASSERT_TRUE(o->write_image(OIIO::TypeDesc::UINT8, px.data()));
    ASSERT_TRUE(o->close());
  }
  const auto r = RunListingLibraries("pyramid " + in.string() + " -o " + out.string() +
                                     " --format tiff --compression none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("libsoffit_codecs"));
  EXPECT_THAT(r.err, HasSubstr("libOpenImageIO"));
  EXPECT_TRUE(fs::exists(out.string() + ".tif"));
}

}  // namespace
}  // namespace soffit
