// ImageMapping: the inverse of a placed image's mapping, canvas pixel -> recorded (distorted)
// image pixel, as every render stage samples an image.
//
//   canvas (x, y) --image_from_canvas--> undistorted pixel --Camera::DistortPixel--> recorded
//
// The camera must be the one canvas_from_image was solved with: AlignedCamera
// (engine/align/alignment.h), which for a pose-less alignment carries the lens the solve
// estimated; the folder form's survey camera has none (and no focal length).
// image_from_canvas is the inverse of the alignment's canvas_from_image, scaled so that w > 0
// on the canvas side the image sees. The Brown-Conrady polynomial folds back far outside the
// frame (with k1 < 0 a distant point maps into the image again), so a point is only mapped
// when its undistorted radius lies within the frame's corners (plus 5%) and inside the range
// where the radial term is monotonic.
//
// Thread safety: immutable; ToImage is const and reentrant.
#pragma once

#include <Eigen/Core>

#include <cstdint>

#include "io/camera.h"

namespace soffit {

class ImageMapping {
 public:
  ImageMapping() = default;
  ImageMapping(const Camera& camera, const Eigen::Matrix3d& canvas_from_image);

  // The recorded pixel that sees canvas point (x, y); false when the lens model does not map
  // it (behind the camera, or outside the radius where the model holds). A true result may
  // still lie outside the frame: see InFrame.
  bool ToImage(double x, double y, double* px, double* py) const {
    const double qx = h_(0, 0) * x + h_(0, 1) * y + h_(0, 2);
    const double qy = h_(1, 0) * x + h_(1, 1) * y + h_(1, 2);
    const double qz = h_(2, 0) * x + h_(2, 1) * y + h_(2, 2);
    if (!(qz > 0)) return false;
    const double nx = (qx / qz - camera_.cx) / camera_.fx;
    const double ny = (qy / qz - camera_.cy) / camera_.fy;
    const double r2 = nx * nx + ny * ny;
    if (!(r2 <= max_r2_)) return false;
    const double radial = 1 + camera_.k1 * r2 + camera_.k2 * r2 * r2;
    const double dx = nx * radial + 2 * camera_.p1 * nx * ny + camera_.p2 * (r2 + 2 * nx * nx);
    const double dy = ny * radial + camera_.p1 * (r2 + 2 * ny * ny) + 2 * camera_.p2 * nx * ny;
    *px = camera_.fx * dx + camera_.cx;
    *py = camera_.fy * dy + camera_.cy;
    return true;
  }
  // Whether a recorded pixel lies in the pixel-centre rectangle [0, w-1] x [0, h-1], the
  // domain every interpolation can serve without leaving the frame.
  bool InFrame(double px, double py) const {
    return px >= 0 && py >= 0 && px <= camera_.width - 1 && py <= camera_.height - 1;
  }
  // ToImage and InFrame over canvas points (x0 + i, y), i < n: `ok[i]` is 1 where both hold,
  // and there `px[i]`, `py[i]` are ToImage's very values (the same operations in the same
  // order); elsewhere they are unspecified. Written without branches so that the compiler
  // computes several pixels per instruction: the mapping was a third of a render (perf,
  // large preset).
  void ToImageRow(double x0, double y, int64_t n, double* __restrict px, double* __restrict py,
                  uint8_t* __restrict ok) const {
    const double a00 = h_(0, 0), a01 = h_(0, 1), a02 = h_(0, 2);
    const double a10 = h_(1, 0), a11 = h_(1, 1), a12 = h_(1, 2);
    const double a20 = h_(2, 0), a21 = h_(2, 1), a22 = h_(2, 2);
    const double cx = camera_.cx, cy = camera_.cy, fx = camera_.fx, fy = camera_.fy;
    const double k1 = camera_.k1, k2 = camera_.k2, p1 = camera_.p1, p2 = camera_.p2;
    const double max_r2 = max_r2_, w1 = camera_.width - 1, h1 = camera_.height - 1;
    for (int64_t i = 0; i < n; ++i) {
      const double x = x0 + static_cast<double>(i);
      const double qx = a00 * x + a01 * y + a02;
      const double qy = a10 * x + a11 * y + a12;
      const double qz = a20 * x + a21 * y + a22;
      const double nx = (qx / qz - cx) / fx;
      const double ny = (qy / qz - cy) / fy;
      const double r2 = nx * nx + ny * ny;
      const double radial = 1 + k1 * r2 + k2 * r2 * r2;
      const double dx = nx * radial + 2 * p1 * nx * ny + p2 * (r2 + 2 * nx * nx);
      const double dy = ny * radial + p1 * (r2 + 2 * ny * ny) + 2 * p2 * nx * ny;
      const double u = fx * dx + cx, v = fy * dy + cy;
      px[i] = u;
      py[i] = v;
      ok[i] = (qz > 0) & (r2 <= max_r2) & (u >= 0) & (v >= 0) & (u <= w1) & (v <= h1);
    }
  }

  const Camera& camera() const { return camera_; }
  const Eigen::Matrix3d& image_from_canvas() const { return h_; }

 private:
  Camera camera_;
  Eigen::Matrix3d h_ = Eigen::Matrix3d::Identity();
  double max_r2_ = 0;  // squared normalised undistorted radius beyond which nothing maps
};

}  // namespace soffit
