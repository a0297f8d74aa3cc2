#include "io/tiff_pyramid_writer.h"

#include <gtest/gtest.h>
#include <tiffio.h>

#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tests/io/pyramid_test_support.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::DecodedImage;
using soffit::testing::Flattened;
using soffit::testing::HaveTool;
using soffit::testing::OiioSubimages;
using soffit::testing::Psnr;
using soffit::testing::Quote;
using soffit::testing::ReadWithOiio;
using soffit::testing::ReferencePyramid;
using soffit::testing::RunCommand;
using soffit::testing::TempDir;
using Layout = TiffPyramidOptions::Layout;
using BigTiff = TiffPyramidOptions::BigTiff;

constexpr uint8_t kBlack[3] = {0, 0, 0};
constexpr double kJpegMinPsnr = 32.0;

PyramidInfo MakeInfo(int64_t w, int64_t h, int channels, SampleType sample = SampleType::kUint8,
                     double mm_per_pixel = 0.25) {
  PyramidInfo info;
  info.width = w;
  info.height = h;
  info.channels = channels;
  info.sample = sample;
  info.mm_per_pixel = mm_per_pixel;
  return info;
}

// One directory of the output as libtiff reads it back, with its pixels decoded.
struct TiffLevel {
  uint32_t width = 0, height = 0, tile_width = 0, tile_height = 0, subfile_type = 0;
  uint16_t samples = 0, bits = 0, compression = 0, photometric = 0, res_unit = 0;
  float x_resolution = 0, y_resolution = 0;
  std::vector<uint8_t> pixels;
};

struct TiffFile {
  bool bigtiff = false;
  int top_level_directories = 0;
  std::vector<TiffLevel> levels;
  std::string description;
  std::string error;
};

bool ReadCurrentDirectory(TIFF* tif, TiffLevel* level, std::string* error) {
  TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &level->width);
  TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &level->height);
  if (!TIFFIsTiled(tif)) {
    *error = "directory is not tiled";
    return false;
  }
  TIFFGetField(tif, TIFFTAG_TILEWIDTH, &level->tile_width);
  TIFFGetField(tif, TIFFTAG_TILELENGTH, &level->tile_height);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SUBFILETYPE, &level->subfile_type);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &level->samples);
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &level->bits);
  TIFFGetField(tif, TIFFTAG_COMPRESSION, &level->compression);
  TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &level->photometric);
  TIFFGetFieldDefaulted(tif, TIFFTAG_RESOLUTIONUNIT, &level->res_unit);
  TIFFGetField(tif, TIFFTAG_XRESOLUTION, &level->x_resolution);
  TIFFGetField(tif, TIFFTAG_YRESOLUTION, &level->y_resolution);
  if (level->compression == COMPRESSION_JPEG) {
    TIFFSetField(tif, TIFFTAG_JPEGCOLORMODE, JPEGCOLORMODE_RGB);
  }
  const int64_t pixel_bytes = level->samples * level->bits / 8;
  const tmsize_t tile_bytes = TIFFTileSize(tif);
  if (tile_bytes != int64_t{level->tile_width} * level->tile_height * pixel_bytes) {
    *error = "unexpected tile size " + std::to_string(tile_bytes);
    return false;
  }
  std::vector<uint8_t> tile(static_cast<size_t>(tile_bytes));
  level->pixels.assign(size_t{level->width} * level->height * pixel_bytes, 0);
  for (uint32_t ty = 0; ty < level->height; ty += level->tile_height) {
    for (uint32_t tx = 0; tx < level->width; tx += level->tile_width) {
      if (TIFFReadTile(tif, tile.data(), tx, ty, 0, 0) < 0) {
        *error = "cannot read tile " + std::to_string(tx) + "," + std::to_string(ty);
        return false;
      }
      const uint32_t w = std::min(level->tile_width, level->width - tx);
      const uint32_t h = std::min(level->tile_height, level->height - ty);
      for (uint32_t r = 0; r < h; ++r) {
        std::memcpy(level->pixels.data() + ((ty + r) * size_t{level->width} + tx) * pixel_bytes,
                    tile.data() + r * size_t{level->tile_width} * pixel_bytes,
                    static_cast<size_t>(w * pixel_bytes));
      }
    }
  }
  return true;
}

std::string g_tiff_error;

int RecordTiffError(TIFF*, void*, const char* module, const char* fmt, va_list ap) {
  char buffer[512];
  std::vsnprintf(buffer, sizeof(buffer), fmt, ap);
  if (g_tiff_error.empty()) g_tiff_error = std::string(module) + ": " + buffer;
  return 1;
}

// Reads every level: the top-level chain, or IFD 0 and its SubIFDs.
TiffFile ReadTiff(const fs::path& path, Layout layout) {
  TiffFile file;
  g_tiff_error.clear();
  TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(options, RecordTiffError, nullptr);
  TIFFOpenOptionsSetWarningHandlerExtR(options, RecordTiffError, nullptr);
  TIFF* tif = TIFFOpenExt(path.c_str(), "r", options);
  TIFFOpenOptionsFree(options);
  if (tif == nullptr) {
    file.error = "cannot open: " + g_tiff_error;
    return file;
  }
  file.bigtiff = TIFFIsBigTIFF(tif);
  file.top_level_directories = TIFFNumberOfDirectories(tif);
  char* description = nullptr;
  if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &description)) file.description = description;
  std::vector<uint64_t> sub_offsets;
  uint16_t sub_count = 0;
  uint64_t* offsets = nullptr;
  if (TIFFGetField(tif, TIFFTAG_SUBIFD, &sub_count, &offsets)) {
    sub_offsets.assign(offsets, offsets + sub_count);
  }
  do {
    TiffLevel level;
    if (!ReadCurrentDirectory(tif, &level, &file.error)) break;
    file.levels.push_back(std::move(level));
    if (layout == Layout::kSubIfd) break;
  } while (TIFFReadDirectory(tif));
  for (uint64_t offset : sub_offsets) {
    if (!file.error.empty()) break;
    if (!TIFFSetSubDirectory(tif, offset)) {
      file.error = "cannot open SubIFD: " + g_tiff_error;
      break;
    }
    TiffLevel level;
    if (!ReadCurrentDirectory(tif, &level, &file.error)) break;
    file.levels.push_back(std::move(level));
  }
  TIFFClose(tif);
  if (file.error.empty() && !g_tiff_error.empty()) file.error = "libtiff: " + g_tiff_error;
  return file;
}

struct Case {
  const char* name;
  int64_t width;
  int64_t height;
  int channels;
  SampleType sample;
  TiffCompression compression;
  Layout layout;
  int tile_size;
  BigTiff bigtiff = BigTiff::kAuto;
};

std::ostream& operator<<(std::ostream& os, const Case& c) { return os << c.name; }

// Checks decoded pixels of level k against the reference: exact for lossless codecs, a PSNR
// bound for JPEG (against the reference flattened onto the background).
void ExpectLevelPixels(const ReferencePyramid& ref, int k, TiffCompression compression,
                       const std::vector<uint8_t>& pixels) {
  if (compression == TiffCompression::kJpeg) {
    const std::vector<uint8_t> expected = Flattened(ref, k, kBlack);
    ASSERT_EQ(pixels.size(), expected.size());
    EXPECT_GT(Psnr(pixels.data(), expected.data(), static_cast<int64_t>(expected.size())),
              kJpegMinPsnr);
  } else {
    ASSERT_EQ(pixels.size(), ref.level(k).size());
    EXPECT_TRUE(pixels == ref.level(k)) << "pixels differ from the reference";
  }
}

// Writes the case and checks every level as libtiff and OpenImageIO read it back.
void WriteAndCheck(const Case& c, const fs::path& out, TiffPyramidOptions options = {}) {
  const PyramidInfo info = MakeInfo(c.width, c.height, c.channels, c.sample);
  ReferencePyramid ref(info);
  options.compression = c.compression;
  options.layout = c.layout;
  options.tile_size = c.tile_size;
  options.bigtiff = c.bigtiff;
  TiffPyramidWriter writer(out, options);
  const Status status = ref.Feed({&writer}, 37);
  ASSERT_TRUE(status.ok()) << status.message();
  EXPECT_EQ(ref.bad_reads(), 0);
  ASSERT_TRUE(fs::exists(out));

  const TiffFile file = ReadTiff(out, c.layout);
  ASSERT_EQ(file.error, "");
  EXPECT_EQ(file.bigtiff, c.bigtiff == BigTiff::kAlways);
  EXPECT_EQ(file.bigtiff, writer.is_bigtiff());
  const int expected_levels = TiffPyramidWriter::LevelsToWrite(info, c.tile_size);
  EXPECT_EQ(writer.levels(), expected_levels);
  ASSERT_EQ(static_cast<int>(file.levels.size()), expected_levels);
  EXPECT_EQ(file.top_level_directories, c.layout == Layout::kChain ? expected_levels : 1);
  EXPECT_EQ(file.description.find("<OME") != std::string::npos, c.layout == Layout::kSubIfd);
  const bool jpeg = c.compression == TiffCompression::kJpeg;
  const bool alpha = c.channels == 2 || c.channels == 4;
  for (int k = 0; k < expected_levels; ++k) {
    SCOPED_TRACE("libtiff, level " + std::to_string(k));
    const TiffLevel& l = file.levels[static_cast<size_t>(k)];
    EXPECT_EQ(l.width, info.level_width(k));
    EXPECT_EQ(l.height, info.level_height(k));
    EXPECT_EQ(l.tile_width, static_cast<uint32_t>(c.tile_size));
    EXPECT_EQ(l.tile_height, static_cast<uint32_t>(c.tile_size));
    EXPECT_EQ(l.subfile_type, k == 0 ? 0u : uint32_t{FILETYPE_REDUCEDIMAGE});
    EXPECT_EQ(l.bits, 8 * BytesPerSample(c.sample));
    EXPECT_EQ(l.samples, jpeg && alpha ? c.channels - 1 : c.channels);
    if (jpeg) {
      EXPECT_EQ(l.photometric, c.channels >= 3 ? PHOTOMETRIC_YCBCR : PHOTOMETRIC_MINISBLACK);
    } else {
      EXPECT_EQ(l.photometric, c.channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
    }
    EXPECT_EQ(l.res_unit, RESUNIT_CENTIMETER);
    EXPECT_NEAR(l.x_resolution, 10.0 / info.mm_per_pixel / (1 << k), 1e-3);
    EXPECT_NEAR(l.y_resolution, 10.0 / info.mm_per_pixel / (1 << k), 1e-3);
    ExpectLevelPixels(ref, k, c.compression, l.pixels);
  }

  // OpenImageIO lists chain levels as subimages; it does not follow SubIFDs, so for that
  // layout it sees level 0 only.
  const int oiio_levels = c.layout == Layout::kChain ? expected_levels : 1;
  EXPECT_EQ(OiioSubimages(out.string()), oiio_levels);
  for (int k = 0; k < oiio_levels; ++k) {
    SCOPED_TRACE("OpenImageIO, level " + std::to_string(k));
    const DecodedImage image = ReadWithOiio(out.string(), k);
    ASSERT_EQ(image.error, "");
    EXPECT_EQ(image.width, info.level_width(k));
    EXPECT_EQ(image.height, info.level_height(k));
    ExpectLevelPixels(ref, k, c.compression, image.pixels);
  }
}

class TiffPyramidWriterCaseTest : public ::testing::TestWithParam<Case> {};

TEST_P(TiffPyramidWriterCaseTest, EveryLevelReadsBackAsTheReference) {
  TempDir dir;
  WriteAndCheck(GetParam(), dir.path() / "out.tif");
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"out.tif"});  // no temporaries left
}

using C = TiffCompression;
using S = SampleType;
INSTANTIATE_TEST_SUITE_P(
    Cases, TiffPyramidWriterCaseTest,
    ::testing::Values(
        Case{"ChainJpegRgb", 1000, 700, 3, S::kUint8, C::kJpeg, Layout::kChain, 256},
        Case{"SubIfdJpegRgb", 1000, 700, 3, S::kUint8, C::kJpeg, Layout::kSubIfd, 256},
        Case{"ChainJpegRgbaFlattened", 700, 513, 4, S::kUint8, C::kJpeg, Layout::kChain, 256},
        Case{"ChainJpegGrey", 601, 433, 1, S::kUint8, C::kJpeg, Layout::kChain, 256},
        Case{"ChainJpegTile512", 1500, 1100, 3, S::kUint8, C::kJpeg, Layout::kChain, 512},
        Case{"ChainDeflateRgba", 700, 513, 4, S::kUint8, C::kDeflate, Layout::kChain, 256},
        Case{"SubIfdDeflateRgba", 700, 513, 4, S::kUint8, C::kDeflate, Layout::kSubIfd, 256},
        Case{"ChainZstdGrey16", 601, 433, 1, S::kUint16, C::kZstd, Layout::kChain, 256},
        Case{"SubIfdZstdRgb16", 601, 433, 3, S::kUint16, C::kZstd, Layout::kSubIfd, 256},
        Case{"ChainDeflateRgba16", 300, 200, 4, S::kUint16, C::kDeflate, Layout::kChain, 128},
        Case{"ChainNoneGreyAlpha", 333, 222, 2, S::kUint8, C::kNone, Layout::kChain, 64},
        Case{"ChainNoneFloat", 150, 99, 1, S::kFloat32, C::kNone, Layout::kChain, 32},
        Case{"SinglePixel", 1, 1, 3, S::kUint8, C::kJpeg, Layout::kChain, 256},
        Case{"OneTileLevel", 256, 256, 3, S::kUint8, C::kDeflate, Layout::kSubIfd, 256},
        Case{"ThinStrip", 1025, 3, 3, S::kUint8, C::kZstd, Layout::kChain, 16},
        Case{"ChainBigTiffJpeg", 700, 513, 3, S::kUint8, C::kJpeg, Layout::kChain, 256,
             BigTiff::kAlways},
        Case{"SubIfdBigTiffZstd", 700, 513, 3, S::kUint8, C::kZstd, Layout::kSubIfd, 256,
             BigTiff::kAlways}),
    [](const ::testing::TestParamInfo<Case>& info) { return std::string(info.param.name); });

TEST(TiffPyramidWriterTest, LevelsStopAtTheFirstLevelThatFitsInOneTile) {
  EXPECT_EQ(TiffPyramidWriter::LevelsToWrite(MakeInfo(1000, 700, 3), 256), 3);  // ..250x175
  EXPECT_EQ(TiffPyramidWriter::LevelsToWrite(MakeInfo(256, 256, 3), 256), 1);
  EXPECT_EQ(TiffPyramidWriter::LevelsToWrite(MakeInfo(257, 3, 3), 256), 2);
  EXPECT_EQ(TiffPyramidWriter::LevelsToWrite(MakeInfo(1, 1, 3), 256), 1);
  EXPECT_EQ(TiffPyramidWriter::LevelsToWrite(MakeInfo(100000, 60000, 3), 512), 9);
}

TEST(TiffPyramidWriterTest, BigTiffEstimateIsConservative) {
  TiffPyramidOptions options;
  options.compression = TiffCompression::kNone;
  // 37000^2 RGB is 4.1 GB of samples at level 0 alone.
  EXPECT_GT(TiffPyramidWriter::EstimateBytes(MakeInfo(37000, 37000, 3), options),
            int64_t{37000} * 37000 * 3 * 4 / 3);
  EXPECT_LT(TiffPyramidWriter::EstimateBytes(MakeInfo(20000, 20000, 3), options), int64_t{1} << 32);
  options.compression = TiffCompression::kZstd;
  EXPECT_GT(TiffPyramidWriter::EstimateBytes(MakeInfo(37000, 37000, 3), options), int64_t{1} << 32);
  // JPEG: well under the raw size, but still above what noise could need.
  options.compression = TiffCompression::kJpeg;
  EXPECT_LT(TiffPyramidWriter::EstimateBytes(MakeInfo(37000, 37000, 3), options), int64_t{1} << 32);
  EXPECT_GT(TiffPyramidWriter::EstimateBytes(MakeInfo(37000, 37000, 3), options),
            int64_t{37000} * 37000 * 3 / 3);
  EXPECT_GT(TiffPyramidWriter::EstimateBytes(MakeInfo(60000, 60000, 4), options), int64_t{1} << 32);
  EXPECT_GT(TiffPyramidWriter::EstimateBytes(MakeInfo(60000, 60000, 1), options), int64_t{1} << 32);
  options.jpeg_quality = 100;
  EXPECT_GT(TiffPyramidWriter::EstimateBytes(MakeInfo(50000, 50000, 1), options),
            int64_t{50000} * 50000 * 3 / 2);
}

TEST(TiffPyramidWriterTest, AutoPicksBigTiffForLargeImagesAndClassicForSmall) {
  TempDir dir;
  const PyramidInfo big = MakeInfo(40000, 40000, 3);
  ReferencePyramid small_ref(MakeInfo(300, 200, 3));
  TiffPyramidOptions options;
  options.compression = TiffCompression::kDeflate;
  {
    // Begin only: the reader is never asked for pixels, and the abandoned writer must clean up.
    TiffPyramidWriter writer(dir.path() / "big.tif", options);
    ASSERT_TRUE(writer.Begin(big, small_ref).ok());
    EXPECT_TRUE(writer.is_bigtiff());
  }
  EXPECT_TRUE(dir.Entries().empty());
  TiffPyramidWriter writer(dir.path() / "small.tif", options);
  ASSERT_TRUE(small_ref.Feed({&writer}).ok());
  EXPECT_FALSE(writer.is_bigtiff());
  EXPECT_FALSE(ReadTiff(dir.path() / "small.tif", Layout::kChain).bigtiff);
}

TEST(TiffPyramidWriterTest, OutputIsTheSameWhateverTheTokenCountAndQueueBound) {
  TempDir dir;
  ReferencePyramid ref(MakeInfo(900, 650, 3));
  auto write = [&](const std::string& name, int tokens, int64_t max_queued) {
    TiffPyramidOptions options;
    options.tile_size = 64;
    options.tokens = tokens;
    options.max_queued_tiles = max_queued;
    TiffPyramidWriter writer(dir.path() / name, options);
    EXPECT_TRUE(ref.Feed({&writer}, 17).ok());
    std::ifstream in(dir.path() / name, std::ios::binary);
    std::stringstream bytes;
    bytes << in.rdbuf();
    return bytes.str();
  };
  const std::string serial = write("a.tif", 1, 1);
  EXPECT_FALSE(serial.empty());
  EXPECT_EQ(write("b.tif", 8, 3) == serial, true);
  EXPECT_EQ(write("c.tif", 0, 4096) == serial, true);
}

TEST(TiffPyramidWriterTest, RejectsJpegFor16BitAndBadOptions) {
  TempDir dir;
  ReferencePyramid ref(MakeInfo(64, 64, 3, SampleType::kUint16));
  TiffPyramidWriter writer(dir.path() / "out.tif");
  const Status status = writer.Begin(ref.info(), ref);
  EXPECT_EQ(status.code(), StatusCode::kInvalidInput);
  EXPECT_NE(status.message().find("JPEG"), std::string::npos) << status.message();
  EXPECT_TRUE(dir.Entries().empty());

  TiffPyramidOptions options;
  options.tile_size = 100;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidInput);
  EXPECT_NE(options.Check().message().find("tile_size"), std::string::npos);
  options = {};
  options.jpeg_quality = 0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidInput);
  options = {};
  options.zstd_level = 30;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidInput);
  EXPECT_TRUE(TiffPyramidOptions{}.Check().ok());
}

TEST(TiffPyramidWriterTest, UnwritableDestinationFailsCleanly) {
  TempDir dir;
  ReferencePyramid ref(MakeInfo(100, 100, 3));
  TiffPyramidWriter missing(dir.path() / "no_such_folder" / "out.tif");
  Status status = ref.Feed({&missing});
  EXPECT_EQ(status.code(), StatusCode::kIoError) << status.message();
  std::ofstream(dir.path() / "a_file") << "x";
  TiffPyramidWriter under_file(dir.path() / "a_file" / "out.tif");
  status = ref.Feed({&under_file});
  EXPECT_FALSE(status.ok());
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"a_file"});
  // A read-only folder (root may write anywhere, so only checked as another user).
  if (::geteuid() != 0) {
    const fs::path locked = dir.path() / "locked";
    fs::create_directory(locked);
    fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
    TiffPyramidWriter read_only(locked / "out.tif");
    EXPECT_EQ(ref.Feed({&read_only}).code(), StatusCode::kIoError);
    fs::permissions(locked, fs::perms::owner_all);
    EXPECT_TRUE(fs::is_empty(locked));
  }
}

TEST(TiffPyramidWriterTest, CallsOutOfOrderAreInternalErrorsAndLeaveNothing) {
  TempDir dir;
  ReferencePyramid ref(MakeInfo(300, 300, 3));  // a 64-pixel grid: 5 x 5 tiles at level 0
  TiffPyramidWriter writer(dir.path() / "out.tif");
  EXPECT_EQ(writer.TileReady(0, 0, 0).code(), StatusCode::kInternal);
  ASSERT_TRUE(writer.Begin(ref.info(), ref).ok());
  EXPECT_EQ(writer.Begin(ref.info(), ref).code(), StatusCode::kInternal);
  EXPECT_EQ(writer.TileReady(0, 5, 0).code(), StatusCode::kInternal);
  EXPECT_EQ(writer.TileReady(0, 0, -1).code(), StatusCode::kInternal);
  EXPECT_EQ(writer.TileReady(10, 0, 0).code(), StatusCode::kInternal);  // 300 px: levels 0..9
  EXPECT_TRUE(writer.TileReady(5, 0, 0).ok());  // below the one-tile level: not stored
  EXPECT_EQ(writer.TileReady(5, 0, 0).code(), StatusCode::kInternal);  // announced twice
  const Status finish = writer.Finish();                               // level 0 never announced
  EXPECT_EQ(finish.code(), StatusCode::kInternal);
  EXPECT_NE(finish.message().find("TIFF tiles not complete"), std::string::npos)
      << finish.message();
  EXPECT_FALSE(fs::exists(dir.path() / "out.tif"));
}

TEST(TiffPyramidWriterTest, AnyTileOrderAndGridGiveTheSameFile) {
  // The writer's own 256-pixel tiles from grids that divide them, straddle them, or are
  // bigger, in Z or raster order: the decoded levels are the same, and so is every byte of the
  // file (level-0 tiles are placed in index order whatever order they complete in).
  TempDir dir;
  const PyramidInfo info = MakeInfo(700, 530, 3);
  TiffPyramidOptions options;
  options.compression = TiffCompression::kDeflate;
  std::vector<std::vector<uint8_t>> first;
  std::string first_bytes;
  for (const auto& [grid, raster] : std::vector<std::pair<int, bool>>{
           {64, false}, {64, true}, {100, false}, {37, true}, {512, false}}) {
    SCOPED_TRACE("grid " + std::to_string(grid) + (raster ? " raster" : " Z order"));
    ReferencePyramid ref(info);
    const fs::path path = dir.path() / "out.tif";
    {
      TiffPyramidWriter writer(path, options);
      const Status status = ref.Feed({&writer}, grid, raster);
      ASSERT_TRUE(status.ok()) << status.message();
    }
    EXPECT_EQ(ref.bad_reads(), 0);
    std::vector<std::vector<uint8_t>> levels;
    for (int k = 0; k < OiioSubimages(path.string()); ++k) {
      const DecodedImage image = ReadWithOiio(path.string(), k);
      ASSERT_TRUE(image.error.empty()) << image.error;
      EXPECT_EQ(image.pixels, ref.level(k)) << "level " << k;
      levels.push_back(image.pixels);
    }
    EXPECT_EQ(levels.size(), 3u);
    if (first.empty()) first = levels;
    EXPECT_EQ(levels, first);
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (first_bytes.empty()) first_bytes = bytes;
    EXPECT_TRUE(bytes == first_bytes) << "the file's bytes depend on the announcement order";
  }
}

// A producer that goes down the canvas a stripe at a time (soffit blend) sets level0_stripe:
// level 0's tiles then lie in the file stripe by stripe, each row by row (a tile in the stripe
// of its last column), so tiles made in that order never wait in the spool. The image is the
// same as row by row.
TEST(TiffPyramidWriterTest, Level0GoesIntoTheFileStripeByStripe) {
  TempDir dir;
  const PyramidInfo info = MakeInfo(1100, 530, 3);  // 5 x 3 tiles of 256
  TiffPyramidOptions options;
  options.compression = TiffCompression::kDeflate;
  options.level0_stripe = 600;  // tile columns 0-1 (last pixels 255, 511), then 2-4
  ReferencePyramid ref(info);
  const fs::path path = dir.path() / "out.tif";
  {
    TiffPyramidWriter writer(path, options);
    const Status status = ref.Feed({&writer}, 64, true);
    ASSERT_TRUE(status.ok()) << status.message();
  }
  for (int k = 0; k < OiioSubimages(path.string()); ++k) {
    const DecodedImage image = ReadWithOiio(path.string(), k);
    ASSERT_TRUE(image.error.empty()) << image.error;
    EXPECT_EQ(image.pixels, ref.level(k)) << "level " << k;
  }
  TIFF* tif = TIFFOpen(path.c_str(), "r");
  ASSERT_NE(tif, nullptr);
  const std::vector<uint32_t> order = {0, 1, 5, 6, 10, 11, 2, 3, 4, 7, 8, 9, 12, 13, 14};
  ASSERT_EQ(TIFFNumberOfTiles(tif), order.size());
  for (size_t i = 1; i < order.size(); ++i) {
    EXPECT_LT(TIFFGetStrileOffset(tif, order[i - 1]), TIFFGetStrileOffset(tif, order[i]))
        << "tile " << order[i];
  }
  TIFFClose(tif);
  options.level0_stripe = -1;
  EXPECT_FALSE(options.Check().ok());
}

TEST(TiffPyramidWriterTest, ReaderErrorLeavesNoFileAndKeepsThePreviousOne) {
  for (const int failing_level : {0, 2}) {
    SCOPED_TRACE("failing level " + std::to_string(failing_level));
    TempDir dir;
    const fs::path out = dir.path() / "out.tif";
    std::ofstream(out) << "previous";
    ReferencePyramid ref(MakeInfo(800, 600, 3));
    ref.InjectReadError(failing_level, 3);
    {
      TiffPyramidOptions options;
      options.tile_size = 64;
      TiffPyramidWriter writer(out, options);
      const Status status = ref.Feed({&writer});
      EXPECT_EQ(status.code(), StatusCode::kIoError);
      EXPECT_NE(status.message().find("injected"), std::string::npos) << status.message();
    }
    EXPECT_EQ(dir.Entries(), std::vector<std::string>{"out.tif"});
    std::ifstream in(out);
    std::string content;
    in >> content;
    EXPECT_EQ(content, "previous");
  }
}

TEST(TiffPyramidWriterTest, AbandonedWriterLeavesNothing) {
  TempDir dir;
  ReferencePyramid ref(MakeInfo(800, 600, 3));
  {
    TiffPyramidWriter writer(dir.path() / "out.tif");
    ASSERT_TRUE(writer.Begin(ref.info(), ref).ok());
    // Half of level 0, then the builder gives up (destroys the sink without Finish).
  }
  EXPECT_TRUE(dir.Entries().empty());
}

// --- The peers' tools: vips, libtiff's tiffinfo, GDAL, OpenSlide. ---

void WriteFile(const fs::path& out, const PyramidInfo& info, TiffPyramidOptions options) {
  ReferencePyramid ref(info);
  TiffPyramidWriter writer(out, options);
  const Status status = ref.Feed({&writer});
  ASSERT_TRUE(status.ok()) << status.message();
}

TEST(TiffPyramidWriterToolsTest, OpensInTiffinfo) {
  if (!HaveTool("tiffinfo"))
    GTEST_SKIP() << "tiffinfo not installed (apt-get install libtiff-tools)";
  TempDir dir;
  for (const auto& [name, compression, layout, channels, bigtiff] :
       {std::tuple{"jpeg.tif", C::kJpeg, Layout::kChain, 3, BigTiff::kAuto},
        std::tuple{"deflate.tif", C::kDeflate, Layout::kSubIfd, 4, BigTiff::kAuto},
        std::tuple{"zstd.tif", C::kZstd, Layout::kChain, 1, BigTiff::kAlways}}) {
    SCOPED_TRACE(name);
    TiffPyramidOptions options;
    options.compression = compression;
    options.layout = layout;
    options.bigtiff = bigtiff;
    const fs::path out = dir.path() / name;
    WriteFile(out, MakeInfo(700, 513, channels), options);
    // -D reads every tile's data (tiffinfo cannot display subsampled YCbCr and says so: that
    // line is tiffinfo's, not a problem with the file).
    const auto r = RunCommand("tiffinfo -D " + Quote(out.string()));
    EXPECT_EQ(r.exit_code, 0) << r.output;
    std::istringstream lines(r.output);
    int directories = 0;
    for (std::string line; std::getline(lines, line);) {
      if (line.find("=== TIFF directory") != std::string::npos) ++directories;
      if (line.rfind("--- SubIFD ", 0) == 0 && line.find(" of chain ") != std::string::npos) {
        ++directories;
      }
      const bool known = line.find("Cannot display data") != std::string::npos;
      EXPECT_TRUE(known || (line.find("rror") == std::string::npos &&
                            line.find("arning") == std::string::npos))
          << line;
    }
    EXPECT_EQ(directories, 3);
  }
}

TEST(TiffPyramidWriterToolsTest, EveryPageOpensInVips) {
  if (!HaveTool("vipsheader") || !HaveTool("vips")) {
    GTEST_SKIP() << "vips not installed (apt-get install libvips-tools)";
  }
  TempDir dir;
  const PyramidInfo info = MakeInfo(1000, 700, 3);
  for (const auto& [name, layout, bigtiff] :
       {std::tuple{"chain.tif", Layout::kChain, BigTiff::kAuto},
        std::tuple{"subifd.tif", Layout::kSubIfd, BigTiff::kAuto},
        std::tuple{"big.tif", Layout::kChain, BigTiff::kAlways}}) {
    TiffPyramidOptions options;
    options.layout = layout;
    options.bigtiff = bigtiff;
    const fs::path out = dir.path() / name;
    WriteFile(out, info, options);
    for (int k = 0; k < 3; ++k) {
      SCOPED_TRACE(out.filename().string() + " level " + std::to_string(k));
      // The chain's levels are pages; SubIFD levels are subifd=0.. of page 0.
      const std::string page = layout == Layout::kChain
                                   ? "[page=" + std::to_string(k) + "]"
                                   : (k == 0 ? "" : "[subifd=" + std::to_string(k - 1) + "]");
      const std::string file = Quote(out.string() + page);
      const auto header = RunCommand("vipsheader -a " + file);
      EXPECT_EQ(header.exit_code, 0) << header.output;
      EXPECT_NE(header.output.find("width: " + std::to_string(info.level_width(k))),
                std::string::npos)
          << header.output;
      EXPECT_NE(header.output.find("height: " + std::to_string(info.level_height(k))),
                std::string::npos)
          << header.output;
      // vips avg decodes every pixel.
      const auto avg = RunCommand("vips avg " + file);
      EXPECT_EQ(avg.exit_code, 0) << avg.output;
      EXPECT_GT(std::atof(avg.output.c_str()), 50.0) << avg.output;
    }
  }
}

TEST(TiffPyramidWriterToolsTest, GdalListsTheOverviews) {
  if (!HaveTool("gdalinfo")) GTEST_SKIP() << "gdalinfo not installed (apt-get install gdal-bin)";
  TempDir dir;
  for (const auto& [compression, channels, bigtiff] :
       {std::tuple{C::kJpeg, 3, BigTiff::kAuto}, std::tuple{C::kDeflate, 4, BigTiff::kAlways}}) {
    TiffPyramidOptions options;
    options.compression = compression;
    options.bigtiff = bigtiff;
    const fs::path out = dir.path() / "gdal.tif";
    WriteFile(out, MakeInfo(1000, 700, channels), options);
    // -checksum decodes every band of the base level.
    const auto r = RunCommand("gdalinfo -checksum " + Quote(out.string()));
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("Size is 1000, 700"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("Overviews: 500x350, 250x175"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("ERROR"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("Warning"), std::string::npos) << r.output;
  }
}

TEST(TiffPyramidWriterToolsTest, OpenSlideReadsTheChainAsLevels) {
  if (!HaveTool("openslide-show-properties")) {
    GTEST_SKIP() << "openslide-show-properties not installed (apt-get install openslide-tools)";
  }
  TempDir dir;
  for (const auto& [compression, bigtiff] :
       {std::pair{C::kJpeg, BigTiff::kAuto}, std::pair{C::kDeflate, BigTiff::kAlways}}) {
    TiffPyramidOptions options;
    options.compression = compression;
    options.bigtiff = bigtiff;
    const fs::path out = dir.path() / "slide.tif";
    WriteFile(out, MakeInfo(1000, 700, 3), options);
    // The properties include a quickhash, for which OpenSlide decodes the smallest level.
    const auto r = RunCommand("openslide-show-properties " + Quote(out.string()));
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("openslide.vendor: 'generic-tiff'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("openslide.level-count: '3'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("openslide.level[2].width: '250'"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("openslide.quickhash-1"), std::string::npos) << r.output;
    if (!HaveTool("openslide-write-png")) continue;
    // A region of level 0 across tile boundaries, decoded by OpenSlide itself (RGBA out).
    const fs::path png = dir.path() / "region.png";
    const auto w = RunCommand("openslide-write-png " + Quote(out.string()) + " 200 150 0 300 200 " +
                              Quote(png.string()));
    ASSERT_EQ(w.exit_code, 0) << w.output;
    const DecodedImage region = ReadWithOiio(png.string());
    ASSERT_EQ(region.error, "");
    ASSERT_EQ(region.channels, 4);
    ReferencePyramid ref(MakeInfo(1000, 700, 3));
    std::vector<uint8_t> rgb;
    for (size_t i = 0; i < region.pixels.size(); i += 4) {
      rgb.insert(rgb.end(), region.pixels.begin() + i, region.pixels.begin() + i + 3);
    }
    const std::vector<uint8_t> expected =
        soffit::testing::Crop(ref.level(0), 1000, 3, 200, 150, 300, 200);
    ASSERT_EQ(rgb.size(), expected.size());
    EXPECT_GE(Psnr(rgb.data(), expected.data(), static_cast<int64_t>(rgb.size())),
              compression == C::kJpeg ? kJpegMinPsnr : 99.0);  // 99: identical
  }
}

}  // namespace
}  // namespace soffit
