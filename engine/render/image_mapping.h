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
    const Mapped m = Map(k_, x, y);
    if (!(m.qz > 0) || !(m.r2 <= max_r2_)) return false;
    *px = m.px;
    *py = m.py;
    return true;
  }
  // Whether a recorded pixel lies in the pixel-centre rectangle [0, w-1] x [0, h-1], the
  // domain every interpolation can serve without leaving the frame.
  bool InFrame(double px, double py) const {
    return px >= 0 && py >= 0 && px <= camera_.width - 1 && py <= camera_.height - 1;
  }
  // ToImage and InFrame over canvas points (x0 + i, y), i < n: `ok[i]` is 1 where both hold,
  // and there `px[i]`, `py[i]` are ToImage's very values (both are Map); elsewhere they are
  // unspecified. Written without branches so that the compiler
  // computes several pixels per instruction: the mapping was a third of a render (perf,
  // large preset).
  void ToImageRow(double x0, double y, int64_t n, double* __restrict px, double* __restrict py,
                  uint8_t* __restrict ok) const {
    const Coefficients k = k_;  // on the stack: the rows written cannot alias it
    const double max_r2 = max_r2_, w1 = camera_.width - 1, h1 = camera_.height - 1;
    for (int64_t i = 0; i < n; ++i) {
      const Mapped m = Map(k, x0 + static_cast<double>(i), y);
      px[i] = m.px;
      py[i] = m.py;
      ok[i] = (m.qz > 0) & (m.r2 <= max_r2) & (m.px >= 0) & (m.py >= 0) & (m.px <= w1) &
              (m.py <= h1);
    }
  }

  const Camera& camera() const { return camera_; }
  const Eigen::Matrix3d& image_from_canvas() const { return h_; }

 private:
  // What the mapping reads, as plain numbers: h_ row-major and the lens.
  struct Coefficients {
    double h[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double fx = 0, fy = 0, cx = 0, cy = 0, k1 = 0, k2 = 0, p1 = 0, p2 = 0;
  };
  struct Mapped {
    double px, py;  // the recorded pixel
    double qz, r2;  // the homogeneous depth and the squared normalised radius, for the tests
  };
  // One formula for ToImage and ToImageRow, without branches.
  static Mapped Map(const Coefficients& k, double x, double y) {
    const double qx = k.h[0] * x + k.h[1] * y + k.h[2];
    const double qy = k.h[3] * x + k.h[4] * y + k.h[5];
    const double qz = k.h[6] * x + k.h[7] * y + k.h[8];
    const double nx = (qx / qz - k.cx) / k.fx;
    const double ny = (qy / qz - k.cy) / k.fy;
    const double r2 = nx * nx + ny * ny;
    const double radial = 1 + k.k1 * r2 + k.k2 * r2 * r2;
    const double dx = nx * radial + 2 * k.p1 * nx * ny + k.p2 * (r2 + 2 * nx * nx);
    const double dy = ny * radial + k.p1 * (r2 + 2 * ny * ny) + 2 * k.p2 * nx * ny;
    return {k.fx * dx + k.cx, k.fy * dy + k.cy, qz, r2};
  }

  Camera camera_;
  Eigen::Matrix3d h_ = Eigen::Matrix3d::Identity();
  Coefficients k_;
  double max_r2_ = 0;  // squared normalised undistorted radius beyond which nothing maps
};

}  // namespace soffit
