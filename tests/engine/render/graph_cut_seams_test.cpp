// Graph-cut seams on two synthetic images side by side, one texture seen by both, with a crack
// that runs from inside their overlap out through the second image: the nearest-feature seam,
// midway through the overlap, crosses the crack; the graph-cut seam goes round its end. Also:
// the owners stay a partition, the automatic scale and the scaled alignment.
#include "engine/render/graph_cut_seams.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "engine/render/footprint_index.h"
#include "engine/render/image_mapping.h"
#include "engine/render/seam_owner.h"

namespace soffit {
namespace {

constexpr int kImageW = 640, kImageH = 480;
constexpr double kShiftB = 440;  // image b's canvas offset: overlap x in [440, 639]
constexpr int64_t kCanvasW = 1080, kCanvasH = 480;
// The crack: rows [kCrackY - 1, kCrackY + 1], from kCrackX0 (a quarter into the overlap) to
// kCrackX1 (well inside image b only).
constexpr int64_t kCrackY = 200, kCrackX0 = 490, kCrackX1 = 900;

class GraphCutSeamsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Camera camera;
    camera.id = "c";
    camera.width = kImageW;
    camera.height = kImageH;
    camera.fx = camera.fy = 500;
    camera.cx = (kImageW - 1) / 2.0;
    camera.cy = (kImageH - 1) / 2.0;
    cameras_ = {camera};
    alignment_.canvas.width = kCanvasW;
    alignment_.canvas.height = kCanvasH;
    for (int i = 0; i < 2; ++i) {
      AlignedImage im;
      im.index = i;
      im.placed = true;
      im.canvas_from_image(0, 2) = i == 0 ? 0 : kShiftB;
      alignment_.images.push_back(im);
      maps_.emplace_back(camera, im.canvas_from_image);
    }
  }

  // The surface: a smooth pattern with fine noise and a dark crack; image b sees it 10%
  // brighter (an exposure difference, the same everywhere).
  static double Surface(int64_t x, int64_t y) {
    uint32_t h = static_cast<uint32_t>(x * 73856093u) ^ static_cast<uint32_t>(y * 19349663u);
    h = (h ^ (h >> 13)) * 0x5bd1e995u;
    const double noise = ((h >> 8) & 0xFF) / 255.0 - 0.5;
    double v = 0.35 + 0.08 * std::sin(0.05 * x) * std::cos(0.04 * y) + 0.06 * noise;
    if (std::abs(y - kCrackY) <= 1 && x >= kCrackX0 && x <= kCrackX1) v *= 0.25;
    return v;
  }

  bool Valid(int image, double x, double y) const {
    double px, py;
    return maps_[static_cast<size_t>(image)].ToImage(x, y, &px, &py) &&
           maps_[static_cast<size_t>(image)].InFrame(px, py);
  }

  // What the renderer's reduced warp gives: validity at the cell centre, the cell's box mean.
  ReducedWarp Warp() const {
    return [this](int image, int scale, const PixelRect& cells, WarpedLayer* out) {
      const double gain = image == 0 ? 1.0 : 1.1;
      out->image = image;
      out->valid_count = 0;
      out->rgb.assign(static_cast<size_t>(cells.pixel_count()) * 3, 0.0f);
      out->valid.assign(static_cast<size_t>(cells.pixel_count()), 0);
      for (int64_t j = 0; j < cells.height; ++j) {
        for (int64_t i = 0; i < cells.width; ++i) {
          const int64_t cx = cells.x + i, cy = cells.y + j;
          const double centre = (scale - 1) / 2.0;
          if (!Valid(image, double(cx * scale) + centre, double(cy * scale) + centre)) continue;
          double sum = 0;
          for (int v = 0; v < scale; ++v) {
            for (int u = 0; u < scale; ++u) sum += Surface(cx * scale + u, cy * scale + v);
          }
          const size_t k = static_cast<size_t>(j * cells.width + i);
          out->valid[k] = 1;
          ++out->valid_count;
          for (int c = 0; c < 3; ++c) {
            out->rgb[k * 3 + c] = static_cast<float>(gain * sum / (scale * scale));
          }
        }
      }
      return Status::Ok();
    };
  }

  // Full-resolution owners (image indices) over the whole canvas, nearest-feature, then
  // rewritten by `labels` when given.
  std::vector<int32_t> Owners(const SeamLabels* labels,
                              std::vector<std::vector<uint8_t>>* valid) const {
    const FootprintIndex index = FootprintIndex::Build(alignment_, cameras_).value();
    const PixelRect whole{0, 0, kCanvasW, kCanvasH};
    valid->assign(2, std::vector<uint8_t>(static_cast<size_t>(whole.pixel_count()), 0));
    for (int l = 0; l < 2; ++l) {
      for (int64_t y = 0; y < kCanvasH; ++y) {
        for (int64_t x = 0; x < kCanvasW; ++x) {
          (*valid)[l][static_cast<size_t>(y * kCanvasW + x)] = Valid(l, double(x), double(y));
        }
      }
    }
    const std::vector<int> images = {0, 1};
    const std::vector<const uint8_t*> ptrs = {(*valid)[0].data(), (*valid)[1].data()};
    std::vector<int32_t> owner(static_cast<size_t>(whole.pixel_count()));
    SeamOwner::Scratch scratch;
    SeamOwner(&index).Assign(whole, images, ptrs, &scratch, owner.data());
    if (labels != nullptr) labels->Apply(whole, images, ptrs, owner.data());
    return owner;
  }

  // Owners met on and beside the crack (rows kCrackY +- 2), as a bit set {a, b}.
  static int OwnersAlongCrack(const std::vector<int32_t>& owner) {
    int seen = 0;
    for (int64_t y = kCrackY - 2; y <= kCrackY + 2; ++y) {
      for (int64_t x = kCrackX0; x <= kCrackX1; ++x) {
        const int32_t o = owner[static_cast<size_t>(y * kCanvasW + x)];
        if (o >= 0) seen |= 1 << o;
      }
    }
    return seen;
  }

  // The seam's column on row y: the first pixel owned by image b.
  static int64_t SeamColumn(const std::vector<int32_t>& owner, int64_t y) {
    for (int64_t x = 0; x < kCanvasW; ++x) {
      if (owner[static_cast<size_t>(y * kCanvasW + x)] == 1) return x;
    }
    return -1;
  }

  std::vector<Camera> cameras_;
  Alignment alignment_;
  std::vector<ImageMapping> maps_;
};

TEST_F(GraphCutSeamsTest, TheCutGoesRoundACrackThatTheNearestSeamCrosses) {
  for (int scale : {4, 8}) {
    GraphCutSeamOptions options;
    GraphCutSeamSummary summary;
    const SeamLabels labels =
        FindGraphCutSeams(alignment_, cameras_, scale, Warp(), options, &summary).value();
    EXPECT_EQ(summary.pairs, 1);
    EXPECT_EQ(summary.pairs_cut, 1);
    EXPECT_GT(summary.relabels, 0);
    std::vector<std::vector<uint8_t>> valid;
    const std::vector<int32_t> nearest = Owners(nullptr, &valid);
    const std::vector<int32_t> cut = Owners(&labels, &valid);
    std::printf(
        "scale %d: %lld free cells, %lld relabels, %.3f s; seam column at the crack row: "
        "nearest %lld, graph cut %lld (crack from %lld)\n",
        scale, static_cast<long long>(summary.free_cells), static_cast<long long>(summary.relabels),
        summary.seconds, static_cast<long long>(SeamColumn(nearest, kCrackY)),
        static_cast<long long>(SeamColumn(cut, kCrackY)), static_cast<long long>(kCrackX0));
    // The nearest-feature seam crosses the crack: both images own some of it.
    EXPECT_EQ(OwnersAlongCrack(nearest), 3);
    EXPECT_EQ(SeamColumn(nearest, kCrackY), 540);
    // The cut does not: one image owns the whole crack and the rows beside it.
    EXPECT_NE(OwnersAlongCrack(cut), 3) << "scale " << scale;
    EXPECT_LT(SeamColumn(cut, kCrackY), kCrackX0 - 2);
    // Still a partition: every covered pixel has a valid owner, no uncovered one has any.
    for (size_t k = 0; k < cut.size(); ++k) {
      const bool covered = valid[0][k] || valid[1][k];
      ASSERT_EQ(cut[k] >= 0, covered) << "pixel " << k;
      if (covered) {
        ASSERT_TRUE(valid[static_cast<size_t>(cut[k])][k]) << "pixel " << k;
      }
    }
  }
}

TEST_F(GraphCutSeamsTest, WithoutStructureTheSeamRunsMidOverlap) {
  // No gradient cost: only the colour difference (uniform: an exposure step) and the centre
  // term decide, so the cut runs through the middle half of the overlap [440, 640).
  GraphCutSeamOptions options;
  options.gradient_weight = 0;
  const SeamLabels labels = FindGraphCutSeams(alignment_, cameras_, 8, Warp(), options).value();
  std::vector<std::vector<uint8_t>> valid;
  const std::vector<int32_t> cut = Owners(&labels, &valid);
  for (int64_t y = 0; y < kCanvasH; ++y) {
    const int64_t x = SeamColumn(cut, y);
    ASSERT_GE(x, 490) << "row " << y;
    ASSERT_LE(x, 590) << "row " << y;
  }
}

TEST(GraphCutSeamsOptionsTest, AutomaticScaleAndScaledAlignment) {
  GraphCutSeamOptions o;
  EXPECT_EQ(AutoSeamScale(148, 1079, 1581, o), 8);  // the tiny survey's overlap
  EXPECT_EQ(AutoSeamScale(10, 1000, 1000, o), 1);
  EXPECT_EQ(AutoSeamScale(1e6, 1000, 1000, o), 64);
  o.max_cells = 1000;
  EXPECT_EQ(AutoSeamScale(148, 1079, 1581, o), 64);  // 17 x 25 cells
  EXPECT_TRUE(o.Check().ok());
  o.scale = 3;
  EXPECT_FALSE(o.Check().ok());

  Alignment a;
  a.canvas.width = 1001;
  a.canvas.height = 17;
  AlignedImage im;
  im.placed = true;
  im.canvas_from_image(0, 2) = 40;
  a.images.push_back(im);
  const Alignment r = ScaledAlignment(a, 8);
  EXPECT_EQ(r.canvas.width, 126);
  EXPECT_EQ(r.canvas.height, 3);
  // Cell 5's centre is canvas x = 8 * 5 + 3.5 = 43.5, i.e. image x 3.5.
  const Eigen::Vector3d cell = r.images[0].canvas_from_image * Eigen::Vector3d(3.5, 0, 1);
  EXPECT_NEAR(cell.x() / cell.z(), 5.0, 1e-12);
}

}  // namespace
}  // namespace soffit
