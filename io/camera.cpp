#include "io/camera.h"

namespace soffit {

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d Camera::Distort(const Eigen::Vector2d& xy) const {
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + k1 * r2 + k2 * r2 * r2;
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d Camera::Undistort(const Eigen::Vector2d& xy_distorted) const {
  if (!has_distortion()) return xy_distorted;
  Eigen::Vector2d xy = xy_distorted;
  // Fixed-point iteration x <- x_d - delta(x): twenty rounds take a typical lens to 1e-12.
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d delta = Distort(xy) - xy;
    xy = xy_distorted - delta;
  }
  return xy;
}

Eigen::Vector2d Camera::Project(const Eigen::Vector3d& p_in_camera) const {
  const Eigen::Vector2d xy = Distort(p_in_camera.head<2>() / p_in_camera.z());
  return {fx * xy.x() + cx, fy * xy.y() + cy};
}

Eigen::Vector2d Camera::UndistortPixel(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d xy = Undistort({(pixel.x() - cx) / fx, (pixel.y() - cy) / fy});
  return {fx * xy.x() + cx, fy * xy.y() + cy};
}

Eigen::Vector2d Camera::DistortPixel(const Eigen::Vector2d& undistorted_pixel) const {
  const Eigen::Vector2d xy =
      Distort({(undistorted_pixel.x() - cx) / fx, (undistorted_pixel.y() - cy) / fy});
  return {fx * xy.x() + cx, fy * xy.y() + cy};
}

Eigen::Vector3d Camera::RayThroughPixel(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d xy = Undistort({(pixel.x() - cx) / fx, (pixel.y() - cy) / fy});
  return {xy.x(), xy.y(), 1.0};
}

}  // namespace soffit
