#include "io/pose.h"

#include <algorithm>
#include <cmath>

namespace soffit {

Eigen::Matrix3d RotationFromRpyDeg(const Eigen::Vector3d& rpy_deg) {
  const Eigen::AngleAxisd roll(DegToRad(rpy_deg.x()), Eigen::Vector3d::UnitX());
  const Eigen::AngleAxisd pitch(DegToRad(rpy_deg.y()), Eigen::Vector3d::UnitY());
  const Eigen::AngleAxisd yaw(DegToRad(rpy_deg.z()), Eigen::Vector3d::UnitZ());
  return (yaw * pitch * roll).toRotationMatrix();
}

Eigen::Vector3d RpyDegFromRotation(const Eigen::Matrix3d& r) {
  // r = Rz(y) Ry(p) Rx(r): r(2,0) = -sin(p), r(2,1) = cos(p) sin(r), r(1,0) = sin(y) cos(p).
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return {RadToDeg(roll), RadToDeg(pitch), RadToDeg(yaw)};
}

}  // namespace soffit
