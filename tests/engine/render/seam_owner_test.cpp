// SeamOwner: owners are a partition of the covered pixels, each the valid image whose border
// is farthest (checked against the distance to every edge), and the same whatever rectangle
// they are computed in.
#include "engine/render/seam_owner.h"

#include <gtest/gtest.h>

#include <vector>

#include "engine/render/image_mapping.h"
#include "tools/synth/synth_layout.h"
#include "tools/synth/synth_params.h"

namespace soffit {
namespace {

class SeamOwnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    layout_ =
        std::make_unique<SynthLayout>(SynthLayout::Create(SynthPreset("tiny").value()).value());
    alignment_.canvas = layout_->canvas();
    for (size_t i = 0; i < layout_->images().size(); ++i) {
      AlignedImage im;
      im.index = static_cast<int>(i);
      im.camera = layout_->images()[i].camera;
      im.placed = true;
      const Eigen::Matrix3d h = layout_->TrueCanvasFromImage(static_cast<int>(i));
      im.canvas_from_image = h / h(2, 2);
      alignment_.images.push_back(im);
      maps_.emplace_back(layout_->cameras()[im.camera], im.canvas_from_image);
    }
    index_ = std::make_unique<FootprintIndex>(
        FootprintIndex::Build(alignment_, layout_->cameras()).value());
  }

  // Owners over `r` with validity from the mappings, as the warper would give it.
  std::vector<int32_t> Owners(const PixelRect& r, std::vector<int>* images,
                              std::vector<std::vector<uint8_t>>* valid) const {
    index_->Query(r, images);
    valid->assign(images->size(), std::vector<uint8_t>(static_cast<size_t>(r.pixel_count()), 0));
    for (size_t l = 0; l < images->size(); ++l) {
      const ImageMapping& m = maps_[static_cast<size_t>((*images)[l])];
      for (int64_t j = 0; j < r.height; ++j) {
        for (int64_t i = 0; i < r.width; ++i) {
          double px, py;
          (*valid)[l][static_cast<size_t>(j * r.width + i)] =
              m.ToImage(double(r.x + i), double(r.y + j), &px, &py) && m.InFrame(px, py);
        }
      }
    }
    std::vector<const uint8_t*> ptrs;
    for (const auto& v : *valid) ptrs.push_back(v.data());
    std::vector<int32_t> owner(static_cast<size_t>(r.pixel_count()));
    SeamOwner seams(index_.get());
    SeamOwner::Scratch scratch;
    seams.Assign(r, *images, ptrs, &scratch, owner.data());
    // Report image indices rather than layer positions.
    for (int32_t& o : owner) {
      if (o >= 0) o = (*images)[static_cast<size_t>(o)];
    }
    return owner;
  }

  std::unique_ptr<SynthLayout> layout_;
  Alignment alignment_;
  std::vector<ImageMapping> maps_;
  std::unique_ptr<FootprintIndex> index_;
};

TEST_F(SeamOwnerTest, OwnersPartitionTheCoveredPixelsByTheFarthestBorder) {
  const PixelRect whole{0, 0, alignment_.canvas.width, alignment_.canvas.height};
  std::vector<int> images;
  std::vector<std::vector<uint8_t>> valid;
  const std::vector<int32_t> owner = Owners(whole, &images, &valid);
  const SeamOwner seams(index_.get());
  int64_t covered = 0, contested = 0;
  std::vector<int64_t> owned(alignment_.images.size(), 0);
  for (int64_t j = 0; j < whole.height; ++j) {
    for (int64_t i = 0; i < whole.width; ++i) {
      const size_t k = static_cast<size_t>(j * whole.width + i);
      int valid_layers = 0;
      int owner_layer = -1;
      for (size_t l = 0; l < images.size(); ++l) {
        if (valid[l][k]) {
          ++valid_layers;
          if (images[l] == owner[k]) owner_layer = static_cast<int>(l);
        }
      }
      if (valid_layers == 0) {
        ASSERT_EQ(owner[k], -1) << "uncovered pixel (" << i << ", " << j << ") has an owner";
        continue;
      }
      ++covered;
      // Exactly one owner, and a valid one.
      ASSERT_GE(owner_layer, 0) << "covered pixel (" << i << ", " << j << ") owned by " << owner[k]
                                << ", which has no sample there";
      ++owned[static_cast<size_t>(owner[k])];
      if (valid_layers < 2 || (i % 5 != 0) || (j % 5 != 0)) continue;
      ++contested;
      // The owner's border is the farthest, by the distance to every edge of every polygon.
      const double mine = seams.BorderDistance(owner[k], double(i), double(j));
      for (size_t l = 0; l < images.size(); ++l) {
        if (!valid[l][k] || images[l] == owner[k]) continue;
        const double other = seams.BorderDistance(images[l], double(i), double(j));
        ASSERT_TRUE(mine > other || (mine == other && owner[k] < images[l]))
            << "pixel (" << i << ", " << j << "): owner " << owner[k] << " at " << mine
            << " px from its border, image " << images[l] << " at " << other;
      }
    }
  }
  EXPECT_GT(covered, whole.pixel_count() / 2);
  EXPECT_GT(contested, 10000);
  // Every image owns some of the canvas (the near-duplicate shares an instant's place, so
  // it may own only a sliver).
  int owners = 0;
  for (int64_t o : owned) owners += o > 0;
  EXPECT_GE(owners, static_cast<int>(alignment_.images.size()) - 2);
}

TEST_F(SeamOwnerTest, OwnersDoNotDependOnTheRectangle) {
  const PixelRect whole{0, 0, alignment_.canvas.width, alignment_.canvas.height};
  std::vector<int> images;
  std::vector<std::vector<uint8_t>> valid;
  const std::vector<int32_t> reference = Owners(whole, &images, &valid);
  // Rectangles of several sizes and offsets prune edges differently; owners must not change.
  for (int64_t size : {17, 64, 250}) {
    for (int64_t y = 0; y < whole.height; y += 3 * size + 11) {
      for (int64_t x = 0; x < whole.width; x += 2 * size + 7) {
        const PixelRect r = PixelRect{x, y, size, size}.Intersection(whole);
        const std::vector<int32_t> owner = Owners(r, &images, &valid);
        for (int64_t j = 0; j < r.height; ++j) {
          for (int64_t i = 0; i < r.width; ++i) {
            ASSERT_EQ(owner[static_cast<size_t>(j * r.width + i)],
                      reference[static_cast<size_t>((r.y + j) * whole.width + r.x + i)])
                << "pixel (" << r.x + i << ", " << r.y + j << ") in a " << size << " rectangle";
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace soffit
