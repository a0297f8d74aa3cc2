// Rigid poses and the rotation convention every part of soffit shares.
//
// Conventions (documented in docs/survey-format.md):
// - World frame: right-handed, metres. For a soffit survey z points up towards the surface.
// - Angles are roll, pitch, yaw in degrees; world_from_body = Rz(yaw) * Ry(pitch) * Rx(roll).
// - A camera frame is OpenCV's: x right, y down, z along the optical axis.
// - `Pose` stores world_from_body: p_in_world = rotation * p_in_body + position.
// Thread safety: plain values.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace soffit {

constexpr double kPi = 3.14159265358979323846;
constexpr double DegToRad(double d) { return d * kPi / 180.0; }
constexpr double RadToDeg(double r) { return r * 180.0 / kPi; }

// world_from_body rotation from roll/pitch/yaw in degrees.
Eigen::Matrix3d RotationFromRpyDeg(const Eigen::Vector3d& rpy_deg);
// Inverse of RotationFromRpyDeg (pitch in [-90, 90] degrees).
Eigen::Vector3d RpyDegFromRotation(const Eigen::Matrix3d& world_from_body);

struct Pose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // world_from_body
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // body origin in world, metres

  static Pose FromRpyDeg(const Eigen::Vector3d& position, const Eigen::Vector3d& rpy_deg) {
    return Pose{RotationFromRpyDeg(rpy_deg), position};
  }
  Eigen::Vector3d rpy_deg() const { return RpyDegFromRotation(rotation); }

  Eigen::Vector3d Apply(const Eigen::Vector3d& p_in_body) const {
    return rotation * p_in_body + position;
  }
  Pose Inverse() const {
    Pose inv;
    inv.rotation = rotation.transpose();
    inv.position = -(inv.rotation * position);
    return inv;
  }
  // (a_from_b * b_from_c) = a_from_c
  Pose operator*(const Pose& b_from_c) const {
    return Pose{rotation * b_from_c.rotation, rotation * b_from_c.position + position};
  }
};

}  // namespace soffit
