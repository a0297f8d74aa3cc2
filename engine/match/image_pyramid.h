// The matcher's image pyramid: the full-resolution grey image and successively downscaled
// copies, with the exact mapping between each level's pixels and full-resolution pixels.
//
// Each level is an area average (cv::INTER_AREA) of the one above, so a level pixel is the
// mean of the full-resolution pixels it covers; with pixel centres at integers,
//   x_full = scale_x * (x_level + 0.5) - 0.5     (and the same for y),
// where scale_x is full width / level width (exactly `downscale^level` when sizes divide).
//
// Memory: owns a copy of the image plus its levels, about 1 + 1/downscale^2 + ... times the
// image (1.33x for downscale 2). Build a pyramid when a pair needs it and drop it after;
// the feature store keeps what must persist.
// Thread safety: immutable after Build(); any number of threads may read it.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "engine/match/gray_image.h"

namespace soffit {

class ImagePyramid {
 public:
  ImagePyramid() = default;
  // `levels` >= 1; `downscale` > 1. A level never gets smaller than 1x1.
  static ImagePyramid Build(const GrayImageView& image, int levels, double downscale);

  int levels() const { return static_cast<int>(levels_.size()); }
  const GrayImage& level(int l) const { return levels_[l]; }
  int width() const { return levels_.empty() ? 0 : levels_[0].width(); }
  int height() const { return levels_.empty() ? 0 : levels_[0].height(); }

  // Homography (an affine map) from level-l pixels to full-resolution pixels.
  Eigen::Matrix3d full_from_level(int l) const;
  Eigen::Matrix3d level_from_full(int l) const;
  // Mean of the x and y scale factors of level l (full-resolution pixels per level pixel).
  double scale(int l) const;
  int64_t bytes() const;

 private:
  std::vector<GrayImage> levels_;
};

}  // namespace soffit
