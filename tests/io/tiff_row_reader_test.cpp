// TiffRowReader: rows as stored, in any order (going back reopens), compressed strips too;
// uncompressed strips read straight from the file, in either byte order; tiled files are
// refused with the file named, so callers fall back to the ImageReader.
#include "io/tiff_row_reader.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tiffio.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace soffit {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

constexpr uint32_t kW = 37, kH = 29;

uint16_t Sample(uint32_t x, uint32_t y, int c) {
  return uint16_t((x * 977 + y * 131 + c * 7919) & 0xFFFF);
}

// A 16-bit RGBA file, 5 rows per strip, or 16 x 16 tiles; `mode` "w", or "wb" / "wl" for
// big- or little-endian.
fs::path Write(const std::string& name, uint16_t compression, bool tiled,
               const char* mode = "w") {
  const fs::path p = fs::path(::testing::TempDir()) / name;
  TIFF* tif = TIFFOpen(p.c_str(), mode);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, kW);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, kH);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, uint16_t(4));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, uint16_t(16));
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  const uint16_t extra = EXTRASAMPLE_UNASSALPHA;
  TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, uint16_t(1), &extra);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, compression);
  if (tiled) {
    TIFFSetField(tif, TIFFTAG_TILEWIDTH, 16u);
    TIFFSetField(tif, TIFFTAG_TILELENGTH, 16u);
    std::vector<uint16_t> tile(16 * 16 * 4, 0);
    for (uint32_t ty = 0; ty < kH; ty += 16) {
      for (uint32_t tx = 0; tx < kW; tx += 16) {
        TIFFWriteTile(tif, tile.data(), tx, ty, 0, 0);
      }
    }
  } else {
    TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 5u);
    std::vector<uint16_t> row(kW * 4);
    for (uint32_t y = 0; y < kH; ++y) {
      for (uint32_t x = 0; x < kW; ++x) {
        for (int c = 0; c < 4; ++c) row[x * 4 + c] = Sample(x, y, c);
      }
      TIFFWriteScanline(tif, row.data(), y, 0);
    }
  }
  TIFFClose(tif);
  return p;
}

// Rows [y, y + n) read with a stride of one spare row (or packed), checked against what was
// written.
void ExpectRows(TiffRowReader& r, uint32_t y, uint32_t n, bool packed = false) {
  const int64_t stride = r.row_bytes() + (packed ? 0 : 8);
  std::vector<uint8_t> buf(static_cast<size_t>(stride * n), 0xAB);
  ASSERT_TRUE(r.Read(y, n, buf.data(), packed ? 0 : stride).ok());
  for (uint32_t j = 0; j < n; ++j) {
    const auto* row = reinterpret_cast<const uint16_t*>(buf.data() + j * stride);
    for (uint32_t x = 0; x < kW; ++x) {
      for (int c = 0; c < 4; ++c) {
        ASSERT_EQ(row[x * 4 + c], Sample(x, y + j, c)) << "row " << y + j << " x " << x;
      }
    }
    if (!packed) {
      EXPECT_EQ(buf[j * stride + r.row_bytes()], 0xAB);  // the gap untouched
    }
  }
}

TEST(TiffRowReaderTest, ReadsRowsAsStoredForwardAndBack) {
  for (const uint16_t compression :
       {uint16_t(COMPRESSION_NONE), uint16_t(COMPRESSION_ADOBE_DEFLATE)}) {
    SCOPED_TRACE(compression);
    auto r = TiffRowReader::Open(Write("rows.tif", compression, false));
    ASSERT_TRUE(r.ok()) << r.status().message();
    TiffRowReader& reader = *r.value();
    EXPECT_EQ(reader.width(), kW);
    EXPECT_EQ(reader.height(), kH);
    EXPECT_EQ(reader.row_bytes(), kW * 8);
    ExpectRows(reader, 0, 3);
    ExpectRows(reader, 7, 11);  // skips rows 3..6, crosses strips
    ExpectRows(reader, 2, 4);   // back: reopens
    ExpectRows(reader, 20, 9);  // to the last row
    EXPECT_FALSE(reader.Read(25, 5, std::vector<uint8_t>(kW * 8 * 5).data()).ok());
  }
}

// Uncompressed strips are read from the file directly (runs of rows across strips in one read
// when packed); the other byte order is left to libtiff, which swaps it.
TEST(TiffRowReaderTest, ReadsUncompressedStripsInEitherByteOrderAndAnyOrder) {
  for (const char* mode : {"wb", "wl"}) {
    SCOPED_TRACE(mode);
    auto r = TiffRowReader::Open(Write(std::string("raw_") + mode + ".tif", COMPRESSION_NONE,
                                       false, mode));
    ASSERT_TRUE(r.ok()) << r.status().message();
    TiffRowReader& reader = *r.value();
    ExpectRows(reader, 0, kH, true);  // every strip, the short last one too
    ExpectRows(reader, 12, 9, true);  // back, mid-strip to mid-strip
    ExpectRows(reader, 3, 1, true);
    ExpectRows(reader, 28, 1);
  }
}

// Part of the columns (soffit blend's stripes): uncompressed read in place, compressed decoded
// through the reader's row buffer; with a stride or packed; forward and back; columns outside
// the image refused.
TEST(TiffRowReaderTest, ReadsPartOfTheColumns) {
  for (const uint16_t compression :
       {uint16_t(COMPRESSION_NONE), uint16_t(COMPRESSION_ADOBE_DEFLATE)}) {
    SCOPED_TRACE(compression);
    auto r = TiffRowReader::Open(Write("columns.tif", compression, false));
    ASSERT_TRUE(r.ok()) << r.status().message();
    TiffRowReader& reader = *r.value();
    struct Part {
      uint32_t y, n, x0, w;
      bool packed;
    };
    for (const Part& p :
         {Part{0, 4, 5, 11, true}, Part{6, 12, 0, 9, false}, Part{3, 2, 30, 7, true},
          Part{20, 9, 0, kW, false}, Part{1, 1, 36, 1, false}}) {
      SCOPED_TRACE(std::to_string(p.y) + " " + std::to_string(p.x0));
      const int64_t bytes = int64_t{p.w} * 8, stride = bytes + (p.packed ? 0 : 16);
      std::vector<uint8_t> buf(static_cast<size_t>(stride * p.n), 0xAB);
      ASSERT_TRUE(reader.ReadColumns(p.y, p.n, p.x0, p.w, buf.data(), p.packed ? 0 : stride).ok());
      for (uint32_t j = 0; j < p.n; ++j) {
        const auto* row = reinterpret_cast<const uint16_t*>(buf.data() + j * stride);
        for (uint32_t i = 0; i < p.w; ++i) {
          for (int c = 0; c < 4; ++c) {
            ASSERT_EQ(row[i * 4 + c], Sample(p.x0 + i, p.y + j, c))
                << "row " << p.y + j << " x " << p.x0 + i;
          }
        }
        if (!p.packed) {
          EXPECT_EQ(buf[j * stride + bytes], 0xAB);  // the gap untouched
        }
      }
    }
    std::vector<uint8_t> buf(kW * 8);
    const Status past = reader.ReadColumns(0, 1, 30, 8, buf.data());
    EXPECT_FALSE(past.ok());
    EXPECT_THAT(past.message(), HasSubstr("columns.tif: columns 30 + 8"));
  }
}

// A file cut short after it was opened: the rows past the new end are an error naming the
// file, and the rows before it still read.
TEST(TiffRowReaderTest, ReportsAnUncompressedFileCutShortNamingIt) {
  const fs::path p = Write("short.tif", COMPRESSION_NONE, false);
  auto r = TiffRowReader::Open(p);
  ASSERT_TRUE(r.ok()) << r.status().message();
  fs::resize_file(p, fs::file_size(p) / 2);
  ExpectRows(*r.value(), 0, 5, true);
  std::vector<uint8_t> buf(kW * 8 * kH);
  const Status s = r.value()->Read(0, kH, buf.data());
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr(p.string() + ": rows"));
}

TEST(TiffRowReaderTest, RefusesTiledFilesNamingThem) {
  const fs::path p = Write("tiled.tif", COMPRESSION_NONE, true);
  auto r = TiffRowReader::Open(p);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr(p.string() + ": TILEWIDTH"));
  EXPECT_FALSE(TiffRowReader::Open(p.parent_path() / "missing.tif").ok());
}

}  // namespace
}  // namespace soffit
