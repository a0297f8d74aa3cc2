// A pinhole camera with Brown-Conrady lens distortion (OpenCV's k1 k2 p1 p2 model), and its
// fixed mounting on the rig.
//
// Pixel convention: the centre of the top-left pixel is (0, 0); x to the right, y down.
// Distortion acts on normalised coordinates (x/z, y/z) exactly as OpenCV's projectPoints, so
// calibrations from OpenCV can be pasted into a survey unchanged.
// Thread safety: plain values; all member functions are const and reentrant.
#pragma once

#include <string>

#include <Eigen/Core>

#include "io/pose.h"

namespace soffit {

struct Camera {
  std::string id;
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
  Pose rig_from_camera;  // the camera's fixed pose in the rig frame

  Eigen::Matrix3d K() const;
  bool has_distortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0; }

  // Normalised undistorted -> normalised distorted.
  Eigen::Vector2d Distort(const Eigen::Vector2d& xy) const;
  // Inverse of Distort by fixed-point iteration; converges for the moderate distortion of
  // inspection lenses (|k1| r^2 well below 1 over the frame).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& xy_distorted) const;

  // A point in the camera frame to a (distorted) pixel. The point must be in front (z > 0).
  Eigen::Vector2d Project(const Eigen::Vector3d& p_in_camera) const;
  // A (distorted) pixel to the undistorted pixel a distortion-free camera would see.
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;
  // An undistorted pixel to the distorted pixel actually recorded.
  Eigen::Vector2d DistortPixel(const Eigen::Vector2d& undistorted_pixel) const;
  // The viewing ray (camera frame, z = 1) through a distorted pixel.
  Eigen::Vector3d RayThroughPixel(const Eigen::Vector2d& pixel) const;
};

}  // namespace soffit
