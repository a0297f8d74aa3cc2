#include "io/layer_placement.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tiffio.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace soffit {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

struct Tags {
  int spp = 4;
  uint16_t extra = EXTRASAMPLE_ASSOCALPHA;
  bool position = true, resolution = true, full = true;
  double x = 0, y = 0;  // pixels
  float res = 150;
};

fs::path Write(const std::string& name, const Tags& t) {
  const fs::path p = fs::path(::testing::TempDir()) / name;
  TIFF* tif = TIFFOpen(p.c_str(), "w");
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 8u);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 4u);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, uint16_t(t.spp));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, uint16_t(8));
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  if (t.spp == 4) TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, uint16_t(1), &t.extra);
  if (t.resolution) {
    TIFFSetField(tif, TIFFTAG_XRESOLUTION, t.res);
    TIFFSetField(tif, TIFFTAG_YRESOLUTION, t.res);
  }
  if (t.position) {
    // nona's way: the offset in resolution units, a 32-bit float quotient.
    TIFFSetField(tif, TIFFTAG_XPOSITION, float(t.x / t.res));
    TIFFSetField(tif, TIFFTAG_YPOSITION, float(t.y / t.res));
  }
  if (t.full) {
    TIFFSetField(tif, TIFFTAG_PIXAR_IMAGEFULLWIDTH, 70001u);
    TIFFSetField(tif, TIFFTAG_PIXAR_IMAGEFULLLENGTH, 50003u);
  }
  std::vector<uint8_t> row(8 * t.spp, 200);
  for (uint32_t y = 0; y < 4; ++y) TIFFWriteScanline(tif, row.data(), y, 0);
  TIFFClose(tif);
  return p;
}

TEST(LayerPlacementTest, ReadsNonaPositionsToTheNearestPixel) {
  Tags t;
  t.x = 65432;  // 436.21334 inches as a float: x 150 comes back 65432.0005
  t.y = 1234;
  const auto p = ReadLayerPlacement(Write("nona.tif", t));
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p->x, 65432);
  EXPECT_EQ(p->y, 1234);
  EXPECT_EQ(p->width, 8);
  EXPECT_EQ(p->height, 4);
  EXPECT_EQ(p->alpha_channel, 3);
  EXPECT_EQ(p->full_width, 70001);
  EXPECT_EQ(p->full_height, 50003);
}

TEST(LayerPlacementTest, AcceptsUnassociatedAlphaAndNoCanvasTags) {
  Tags t;
  t.extra = EXTRASAMPLE_UNASSALPHA;
  t.full = false;
  t.res = 1;
  t.x = 17;
  const auto p = ReadLayerPlacement(Write("plain.tif", t));
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p->x, 17);
  EXPECT_EQ(p->full_width, 0);
}

TEST(LayerPlacementTest, NamesTheFileAndTheTagThatIsWrong) {
  Tags no_alpha;
  no_alpha.spp = 3;
  const fs::path a = Write("rgb.tif", no_alpha);
  EXPECT_THAT(ReadLayerPlacement(a).status().message(),
              HasSubstr(a.string() + ": EXTRASAMPLES: no alpha channel"));
  Tags no_position;
  no_position.position = false;
  EXPECT_THAT(ReadLayerPlacement(Write("nopos.tif", no_position)).status().message(),
              HasSubstr("nopos.tif: XPOSITION: missing"));
  Tags no_resolution;
  no_resolution.resolution = false;
  EXPECT_THAT(ReadLayerPlacement(Write("nores.tif", no_resolution)).status().message(),
              HasSubstr("nores.tif: XRESOLUTION: missing"));
  Tags between;
  between.res = 1;
  between.x = 10.5;
  EXPECT_THAT(ReadLayerPlacement(Write("half.tif", between)).status().message(),
              HasSubstr("half.tif: XPOSITION: 10.500000 pixels is not a whole pixel offset"));
  const fs::path text = fs::path(::testing::TempDir()) / "not_a.tif";
  std::ofstream(text) << "hello";
  const auto r = ReadLayerPlacement(text);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_THAT(r.status().message(), HasSubstr("not_a.tif: not a readable TIFF"));
  EXPECT_EQ(ReadLayerPlacement("/nonexistent/x.tif").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace soffit
