#include "io/tiff_tile_reader.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "io/image_reader.h"
#include "io/tiff_pyramid_writer.h"
#include "tests/io/pyramid_test_support.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::ReferencePyramid;
using soffit::testing::TempDir;

PyramidInfo MakeInfo(int64_t w, int64_t h, int channels, SampleType sample) {
  PyramidInfo info;
  info.width = w;
  info.height = h;
  info.channels = channels;
  info.sample = sample;
  return info;
}

// A flat tiled TIFF of the reference texture, written by the pyramid writer.
fs::path WriteTiled(const TempDir& dir, const std::string& name, const PyramidInfo& info,
                    TiffCompression compression, int tile_size) {
  const fs::path path = dir.path() / name;
  TiffPyramidOptions options;
  options.flat = true;
  options.tile_size = tile_size;
  options.compression = compression;
  ReferencePyramid ref(info);
  TiffPyramidWriter writer(path, options);
  const Status status = ref.Feed({&writer});
  EXPECT_TRUE(status.ok()) << status.message();
  return path;
}

// Every tile through TiffTileReader equals the same rectangle through ImageReader (the
// OpenImageIO route), inside the image.
void ExpectSameAsImageReader(const fs::path& path, const PyramidInfo& info, int ts) {
  std::unique_ptr<TiffTileReader> tiles =
      TiffTileReader::Open(path, ts, info.channels, info.sample);
  ASSERT_NE(tiles, nullptr) << path;
  ImageReader reader;
  const int64_t bpp = info.bytes_per_pixel();
  std::vector<uint8_t> tile(static_cast<size_t>(tiles->tile_bytes()));
  for (int64_t ty = 0; ty * ts < info.height; ++ty) {
    for (int64_t tx = 0; tx * ts < info.width; ++tx) {
      ASSERT_TRUE(tiles->ReadTile(tx, ty, tile.data()).ok());
      const int64_t w = std::min<int64_t>(ts, info.width - tx * ts);
      const int64_t h = std::min<int64_t>(ts, info.height - ty * ts);
      std::vector<uint8_t> want(static_cast<size_t>(w * h * bpp));
      ASSERT_TRUE(
          reader.Read(path, tx * ts, ty * ts, w, h, 0, info.channels, info.sample, want.data())
              .ok());
      for (int64_t y = 0; y < h; ++y) {
        ASSERT_EQ(std::memcmp(tile.data() + y * ts * bpp, want.data() + y * w * bpp,
                              static_cast<size_t>(w * bpp)),
                  0)
            << path.filename() << " tile (" << tx << "," << ty << ") row " << y;
      }
    }
  }
}

TEST(TiffTileReaderTest, JpegYcbcrDeflateRgbAndGreyReadAsImageReaderReadsThem) {
  TempDir dir;
  const PyramidInfo rgb = MakeInfo(300, 200, 3, SampleType::kUint8);
  ExpectSameAsImageReader(WriteTiled(dir, "jpeg.tif", rgb, TiffCompression::kJpeg, 64), rgb, 64);
  ExpectSameAsImageReader(WriteTiled(dir, "deflate.tif", rgb, TiffCompression::kDeflate, 64), rgb,
                          64);
  const PyramidInfo grey = MakeInfo(130, 70, 1, SampleType::kUint8);
  ExpectSameAsImageReader(WriteTiled(dir, "grey.tif", grey, TiffCompression::kJpeg, 32), grey, 32);
  const PyramidInfo deep = MakeInfo(100, 90, 3, SampleType::kUint16);
  ExpectSameAsImageReader(WriteTiled(dir, "deep.tif", deep, TiffCompression::kZstd, 48), deep, 48);
}

TEST(TiffTileReaderTest, OtherLayoutsAreLeftToImageReader) {
  TempDir dir;
  const PyramidInfo rgb = MakeInfo(300, 200, 3, SampleType::kUint8);
  const fs::path tiled = WriteTiled(dir, "tiled.tif", rgb, TiffCompression::kDeflate, 64);
  EXPECT_NE(TiffTileReader::Open(tiled, 64, 3, SampleType::kUint8), nullptr);
  EXPECT_EQ(TiffTileReader::Open(tiled, 128, 3, SampleType::kUint8), nullptr);   // tile size
  EXPECT_EQ(TiffTileReader::Open(tiled, 64, 1, SampleType::kUint8), nullptr);    // channels
  EXPECT_EQ(TiffTileReader::Open(tiled, 64, 3, SampleType::kUint16), nullptr);   // depth
  EXPECT_EQ(TiffTileReader::Open(tiled, 64, 3, SampleType::kFloat32), nullptr);  // float
  const PyramidInfo rgba = MakeInfo(100, 100, 4, SampleType::kUint8);
  const fs::path alpha = WriteTiled(dir, "rgba.tif", rgba, TiffCompression::kDeflate, 64);
  EXPECT_EQ(TiffTileReader::Open(alpha, 64, 4, SampleType::kUint8), nullptr);  // alpha
  EXPECT_EQ(TiffTileReader::Open(dir.path() / "missing.tif", 64, 3, SampleType::kUint8), nullptr);
  const fs::path text = dir.path() / "not.tif";
  std::ofstream(text) << "not a TIFF";
  EXPECT_EQ(TiffTileReader::Open(text, 64, 3, SampleType::kUint8), nullptr);
}

TEST(TiffTileReaderTest, ATruncatedFileIsAnErrorNamingTheTile) {
  TempDir dir;
  const PyramidInfo rgb = MakeInfo(256, 256, 3, SampleType::kUint8);
  const fs::path path = WriteTiled(dir, "cut.tif", rgb, TiffCompression::kDeflate, 64);
  std::unique_ptr<TiffTileReader> tiles = TiffTileReader::Open(path, 64, 3, SampleType::kUint8);
  ASSERT_NE(tiles, nullptr);
  // Level 0's tiles come first in the file: cutting it to a third loses the last ones.
  fs::resize_file(path, fs::file_size(path) / 3);
  std::vector<uint8_t> tile(static_cast<size_t>(tiles->tile_bytes()));
  const Status status = tiles->ReadTile(3, 3, tile.data());
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find("cut.tif: tile (3,3)"), std::string::npos) << status.message();
}

}  // namespace
}  // namespace soffit
