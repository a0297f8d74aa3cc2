// The output canvas: a regular pixel grid on the survey's reference plane, and the homographies
// between it and the images.
//
// Canvas pixel (x, y), with pixel centres at integers like image pixels, sits on the plane at
//   u = u_min + x * gsd,   v = v_min + y * gsd        (gsd in metres per pixel).
// `canvas_from_image` maps *undistorted* image pixels (Camera::UndistortPixel) to canvas
// pixels; for a distortion-free camera that is the recorded pixel itself.
// Thread safety: plain values.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "io/camera.h"
#include "io/pose.h"
#include "io/survey.h"

namespace soffit {

struct CanvasGeometry {
  Plane plane;
  double gsd_m = 0.0005;
  int64_t width = 0;
  int64_t height = 0;

  static CanvasGeometry ForSurvey(const Survey& survey);  // planes[0] at output.gsd_mm

  int64_t pixel_count() const { return width * height; }
  // (u, v, 1) = plane_from_canvas * (x, y, 1)
  Eigen::Matrix3d plane_from_canvas() const;
  Eigen::Vector2d CanvasFromUv(const Eigen::Vector2d& uv) const;
  Eigen::Vector2d UvFromCanvas(const Eigen::Vector2d& xy) const;
};

// Homography from undistorted pixels of `camera` on a rig at `world_from_rig` to the canvas.
// The camera must see the plane from one side (it never contains the camera centre).
Eigen::Matrix3d CanvasFromImage(const Camera& camera, const Pose& world_from_rig,
                                const CanvasGeometry& canvas);

// Applies a homography to a point (with the perspective division).
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& p);

// Where the camera's optical ray through `pixel` (distorted) meets the plane, in world metres.
// Returns false when the ray is parallel to the plane or points away from it.
bool IntersectPlane(const Camera& camera, const Pose& world_from_camera, const Plane& plane,
                    const Eigen::Vector2d& pixel, Eigen::Vector3d* point_in_world);

}  // namespace soffit
