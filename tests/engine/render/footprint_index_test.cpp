// FootprintIndex: polygons trace the undistorted frame border on the canvas, queries agree
// with brute force and never miss an image that has a valid sample in the rectangle.
#include "engine/render/footprint_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "engine/render/image_mapping.h"
#include "io/canvas.h"
#include "tools/synth/synth_layout.h"
#include "tools/synth/synth_params.h"

namespace soffit {
namespace {

struct Fixture {
  SynthLayout layout;
  Alignment alignment;
};

// A tiny survey's true geometry, without pixels.
Fixture MakeFixture() {
  SynthParams p = SynthPreset("tiny").value();
  Fixture f{SynthLayout::Create(p).value(), {}};
  f.alignment.canvas = f.layout.canvas();
  for (size_t i = 0; i < f.layout.images().size(); ++i) {
    AlignedImage im;
    im.index = static_cast<int>(i);
    im.path = f.layout.images()[i].path;
    im.camera = f.layout.images()[i].camera;
    im.placed = true;
    const Eigen::Matrix3d h = f.layout.TrueCanvasFromImage(static_cast<int>(i));
    im.canvas_from_image = h / h(2, 2);
    f.alignment.images.push_back(im);
  }
  return f;
}

std::vector<int> BruteForce(const FootprintIndex& index, const PixelRect& r) {
  std::vector<int> out;
  const double m = index.options().margin_px;
  for (const Footprint& fp : index.footprints()) {
    if (FootprintIndex::PolygonMeetsRect(fp.polygon, r.x - m, r.y - m, r.x_end() - 1 + m,
                                         r.y_end() - 1 + m)) {
      out.push_back(fp.image);
    }
  }
  return out;
}

TEST(FootprintIndexTest, PolygonsTraceTheUndistortedFrameBorder) {
  const Fixture f = MakeFixture();
  FootprintIndexOptions o;
  o.samples_per_side = 8;
  const FootprintIndex index = FootprintIndex::Build(f.alignment, f.layout.cameras(), o).value();
  ASSERT_EQ(index.footprints().size(), f.alignment.images.size());
  for (const AlignedImage& im : f.alignment.images) {
    const Footprint* fp = index.footprint(im.index);
    ASSERT_NE(fp, nullptr);
    const Camera& cam = f.layout.cameras()[im.camera];
    ASSERT_EQ(fp->polygon.size(), 32u);
    // Vertex 0 is the top-left pixel centre, vertex 8 the top-right one, vertex 16 the
    // bottom-right one: through the lens model and the homography.
    const auto expect_at = [&](size_t v, double x, double y) {
      const Eigen::Vector2d want =
          ApplyHomography(im.canvas_from_image, cam.UndistortPixel({x, y}));
      EXPECT_NEAR((fp->polygon[v] - want).norm(), 0, 1e-9)
          << "image " << im.index << " vertex " << v;
    };
    expect_at(0, 0, 0);
    expect_at(8, cam.width - 1, 0);
    expect_at(16, cam.width - 1, cam.height - 1);
    expect_at(24, 0, cam.height - 1);
    // The canvas is at the images' GSD: the footprint is about the frame's size (barrel
    // distortion undone stretches the corners a little).
    EXPECT_NEAR(fp->canvas_per_image_px, 1.0, 0.05);
    EXPECT_GT(fp->area_px, 0.95 * (cam.width - 1) * (cam.height - 1));
    EXPECT_LT(fp->area_px, 1.25 * (cam.width - 1) * (cam.height - 1));
  }
}

TEST(FootprintIndexTest, QueriesAgreeWithBruteForce) {
  const Fixture f = MakeFixture();
  const FootprintIndex index = FootprintIndex::Build(f.alignment, f.layout.cameras()).value();
  std::mt19937 rng(7);
  const int64_t w = f.alignment.canvas.width, h = f.alignment.canvas.height;
  std::uniform_int_distribution<int64_t> x(-300, w + 300), y(-300, h + 300);
  std::uniform_int_distribution<int64_t> size(1, 700);
  std::vector<int> got;
  int nonempty = 0;
  for (int i = 0; i < 3000; ++i) {
    const PixelRect r{x(rng), y(rng), size(rng), size(rng)};
    index.Query(r, &got);
    EXPECT_EQ(got, BruteForce(index, r)) << r.x << "," << r.y << " " << r.width << "x" << r.height;
    EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
    nonempty += !got.empty();
  }
  EXPECT_GT(nonempty, 1000);
}

TEST(FootprintIndexTest, NeverMissesAnImageWithAValidSample) {
  const Fixture f = MakeFixture();
  const FootprintIndex index = FootprintIndex::Build(f.alignment, f.layout.cameras()).value();
  std::vector<ImageMapping> maps;
  for (const AlignedImage& im : f.alignment.images) {
    maps.emplace_back(f.layout.cameras()[im.camera], im.canvas_from_image);
  }
  std::vector<int> got;
  int64_t checked = 0;
  for (int64_t y = -3; y < f.alignment.canvas.height + 3; y += 3) {
    for (int64_t x = -3; x < f.alignment.canvas.width + 3; x += 3) {
      index.Query({x, y, 1, 1}, &got);
      for (size_t i = 0; i < maps.size(); ++i) {
        double px, py;
        if (!maps[i].ToImage(static_cast<double>(x), static_cast<double>(y), &px, &py) ||
            !maps[i].InFrame(px, py)) {
          continue;
        }
        ++checked;
        ASSERT_TRUE(std::binary_search(got.begin(), got.end(), static_cast<int>(i)))
            << "pixel (" << x << ", " << y << ") is in image " << i << " at (" << px << ", " << py
            << ") but the query missed it";
      }
    }
  }
  EXPECT_GT(checked, 100000);
}

TEST(FootprintIndexTest, UnplacedImagesHaveNoFootprint) {
  Fixture f = MakeFixture();
  f.alignment.images[3].placed = false;
  f.alignment.images[3].reason = "test";
  const FootprintIndex index = FootprintIndex::Build(f.alignment, f.layout.cameras()).value();
  EXPECT_EQ(index.footprint(3), nullptr);
  EXPECT_EQ(index.footprints().size(), f.alignment.images.size() - 1);
  std::vector<int> got;
  index.Query({-100000, -100000, 300000, 300000}, &got);
  EXPECT_EQ(std::count(got.begin(), got.end(), 3), 0);
  EXPECT_EQ(got.size(), f.alignment.images.size() - 1);
}

TEST(FootprintIndexTest, RejectsAMappingThatSeesTheHorizon) {
  Fixture f = MakeFixture();
  // A strong perspective term puts the line w = 0 through the frame.
  Eigen::Matrix3d& h = f.alignment.images[2].canvas_from_image;
  h(2, 0) = -1.0 / 300.0;
  const Result<FootprintIndex> r = FootprintIndex::Build(f.alignment, f.layout.cameras());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("images[2].canvas_from_image"), std::string::npos)
      << r.status().message();
}

TEST(FootprintIndexTest, OverlapWidthsSeeAlongAndSideOverlaps) {
  const Fixture f = MakeFixture();
  const FootprintIndex index = FootprintIndex::Build(f.alignment, f.layout.cameras()).value();
  const std::vector<double> w = index.OverlapWidths();
  ASSERT_FALSE(w.empty());
  EXPECT_TRUE(std::is_sorted(w.begin(), w.end()));
  // 640 x 480 frames, 30% side overlap: the narrowest overlaps are about 0.3 x 480 wide;
  // 70% along: the widest about 0.7 x 640.
  EXPECT_GT(w.back(), 350);
  EXPECT_LT(w[w.size() / 10], 250);
}

}  // namespace
}  // namespace soffit
