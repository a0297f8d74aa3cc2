#include "engine/match/image_pyramid.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/check.h"

namespace soffit {

ImagePyramid ImagePyramid::Build(const GrayImageView& image, int levels, double downscale) {
  SOFFIT_CHECK(levels >= 1 && downscale > 1, "levels " << levels << ", downscale " << downscale);
  SOFFIT_CHECK(!image.empty(), "empty image");
  SOFFIT_CHECK(image.stride >= image.width,
               "stride " << image.stride << " < width " << image.width);
  ImagePyramid p;
  p.levels_.reserve(levels);
  p.levels_.push_back(GrayImage::CopyOf(image));
  for (int l = 1; l < levels; ++l) {
    const GrayImage& above = p.levels_.back();
    const int w = std::max(1, static_cast<int>(std::lround(above.width() / downscale)));
    const int h = std::max(1, static_cast<int>(std::lround(above.height() / downscale)));
    GrayImage next(w, h);
    const cv::Mat src(above.height(), above.width(), CV_8UC1, const_cast<uint8_t*>(above.data()));
    cv::Mat dst(h, w, CV_8UC1, next.mutable_data());
    cv::resize(src, dst, dst.size(), 0, 0, cv::INTER_AREA);
    SOFFIT_CHECK(dst.data == next.mutable_data(), "cv::resize reallocated its output");
    p.levels_.push_back(std::move(next));
  }
  return p;
}

Eigen::Matrix3d ImagePyramid::full_from_level(int l) const {
  SOFFIT_CHECK(l >= 0 && l < levels(), "level " << l << " of " << levels());
  const double sx = static_cast<double>(width()) / levels_[l].width();
  const double sy = static_cast<double>(height()) / levels_[l].height();
  Eigen::Matrix3d m;
  m << sx, 0, 0.5 * sx - 0.5,  //
      0, sy, 0.5 * sy - 0.5,   //
      0, 0, 1;
  return m;
}

Eigen::Matrix3d ImagePyramid::level_from_full(int l) const {
  const Eigen::Matrix3d f = full_from_level(l);
  Eigen::Matrix3d m;
  m << 1 / f(0, 0), 0, -f(0, 2) / f(0, 0),  //
      0, 1 / f(1, 1), -f(1, 2) / f(1, 1),   //
      0, 0, 1;
  return m;
}

double ImagePyramid::scale(int l) const {
  const Eigen::Matrix3d f = full_from_level(l);
  return 0.5 * (f(0, 0) + f(1, 1));
}

int64_t ImagePyramid::bytes() const {
  int64_t total = 0;
  for (const GrayImage& g : levels_) total += g.bytes();
  return total;
}

}  // namespace soffit
