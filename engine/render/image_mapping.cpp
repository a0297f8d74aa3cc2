#include "engine/render/image_mapping.h"

#include <algorithm>
#include <cmath>

namespace soffit {

ImageMapping::ImageMapping(const Camera& camera, const Eigen::Matrix3d& canvas_from_image)
    : camera_(camera) {
  h_ = canvas_from_image.inverse();
  // Scale so that w > 0 where the frame centre lands, whatever sign the normalised
  // canvas_from_image left on its inverse.
  const Eigen::Vector2d centre =
      camera.UndistortPixel({0.5 * (camera.width - 1), 0.5 * (camera.height - 1)});
  const Eigen::Vector3d c = canvas_from_image * centre.homogeneous();
  if ((h_ * c).z() < 0) h_ = -h_;
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) k_.h[3 * r + col] = h_(r, col);
  }
  k_.fx = camera.fx, k_.fy = camera.fy, k_.cx = camera.cx, k_.cy = camera.cy;
  k_.k1 = camera.k1, k_.k2 = camera.k2, k_.p1 = camera.p1, k_.p2 = camera.p2;

  // The frame's largest undistorted radius, from its corners.
  double corner_r2 = 0;
  for (double x : {-0.5, camera.width - 0.5}) {
    for (double y : {-0.5, camera.height - 0.5}) {
      const Eigen::Vector2d n =
          camera.Undistort({(x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy});
      corner_r2 = std::max(corner_r2, n.squaredNorm());
    }
  }
  max_r2_ = corner_r2 * 1.05 * 1.05;
  // d/dr [r (1 + k1 r^2 + k2 r^4)] = 1 + 3 k1 r^2 + 5 k2 r^4 must stay positive up to the
  // limit; step out in r^2 and stop before the first turning point.
  const double step = max_r2_ / 256;
  for (double r2 = step; r2 <= max_r2_; r2 += step) {
    if (1 + 3 * camera.k1 * r2 + 5 * camera.k2 * r2 * r2 <= 0.05) {
      max_r2_ = r2 - step;
      break;
    }
  }
}

}  // namespace soffit
