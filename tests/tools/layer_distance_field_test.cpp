#include "tools/layer_distance_field.h"

#include <gtest/gtest.h>
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

namespace soffit {
namespace {

namespace fs = std::filesystem;

// A 400 x 240 RGBA layer whose alpha covers [40, 360) x [20, 220): the border is 40 px from
// the left and right edges of the image and 20 px from the top and bottom.
fs::path WriteLayer() {
  const fs::path p = fs::path(::testing::TempDir()) / "distance_layer.tif";
  TIFF* tif = TIFFOpen(p.c_str(), "w");
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 400u);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 240u);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, uint16_t(4));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, uint16_t(8));
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  const uint16_t extra = EXTRASAMPLE_UNASSALPHA;
  TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, uint16_t(1), &extra);
  std::vector<uint8_t> row(400 * 4);
  for (uint32_t y = 0; y < 240; ++y) {
    for (int x = 0; x < 400; ++x) {
      row[x * 4 + 3] = (x >= 40 && x < 360 && y >= 20 && y < 220) ? 255 : 0;
    }
    TIFFWriteScanline(tif, row.data(), y, 0);
  }
  TIFFClose(tif);
  return p;
}

// Bilinear between cell centres, as soffit blend reads the field.
float At(const DistanceField& f, double u, double v) {
  const double gx = (u + 0.5) / f.scale - 0.5 + 1, gy = (v + 0.5) / f.scale - 0.5 + 1;
  const int cx = std::clamp(int(std::floor(gx)), 0, f.cells_x - 2);
  const int cy = std::clamp(int(std::floor(gy)), 0, f.cells_y - 2);
  const double fx = std::clamp(gx - cx, 0.0, 1.0), fy = std::clamp(gy - cy, 0.0, 1.0);
  const double top = f.at(cx, cy) + fx * (f.at(cx + 1, cy) - f.at(cx, cy));
  const double bottom = f.at(cx, cy + 1) + fx * (f.at(cx + 1, cy + 1) - f.at(cx, cy + 1));
  return float(top + fy * (bottom - top));
}

TEST(LayerDistanceFieldTest, DistancesToTheAlphaBorder) {
  const fs::path p = WriteLayer();
  LayerPlacement place;
  place.width = 400, place.height = 240, place.channels = 4, place.alpha_channel = 3;
  ImageReader reader;
  for (int scale : {4, 8}) {
    const Result<DistanceField> f = ComputeDistanceField(reader, p, place, scale);
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_EQ(f->cells_x, 400 / scale + 2);
    // The nearest border from (200, 120) is the top/bottom one, 100 px away.
    EXPECT_NEAR(At(*f, 200, 120), 100, scale);
    // Near the left border, the distance is the distance to it.
    EXPECT_NEAR(At(*f, 70, 120), 30, scale);
    // Outside the alpha: nothing.
    EXPECT_LE(At(*f, 10, 120), scale * 0.5);
    // Deeper is farther, along a line to the centre.
    float previous = -1;
    for (int x = 44; x <= 200; x += 8) {
      const float d = At(*f, x, 120);
      EXPECT_GE(d, previous - 1e-3) << x;
      previous = d;
    }
  }
  EXPECT_FALSE(ComputeDistanceField(reader, "/nonexistent.tif", place, 4).ok());
}

}  // namespace
}  // namespace soffit
