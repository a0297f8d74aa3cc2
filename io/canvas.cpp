#include "io/canvas.h"

#include <cmath>

namespace soffit {

CanvasGeometry CanvasGeometry::ForSurvey(const Survey& survey) {
  CanvasGeometry c;
  if (survey.planes.empty()) return c;
  c.plane = survey.planes.front();
  c.gsd_m = survey.output.gsd_mm / 1000.0;
  c.width = static_cast<int64_t>(std::ceil((c.plane.u_max - c.plane.u_min) / c.gsd_m));
  c.height = static_cast<int64_t>(std::ceil((c.plane.v_max - c.plane.v_min) / c.gsd_m));
  return c;
}

Eigen::Matrix3d CanvasGeometry::plane_from_canvas() const {
  Eigen::Matrix3d m;
  m << gsd_m, 0, plane.u_min, 0, gsd_m, plane.v_min, 0, 0, 1;
  return m;
}

Eigen::Vector2d CanvasGeometry::CanvasFromUv(const Eigen::Vector2d& uv) const {
  return {(uv.x() - plane.u_min) / gsd_m, (uv.y() - plane.v_min) / gsd_m};
}

Eigen::Vector2d CanvasGeometry::UvFromCanvas(const Eigen::Vector2d& xy) const {
  return {plane.u_min + xy.x() * gsd_m, plane.v_min + xy.y() * gsd_m};
}

Eigen::Matrix3d CanvasFromImage(const Camera& camera, const Pose& world_from_rig,
                                const CanvasGeometry& canvas) {
  const Pose world_from_camera = world_from_rig * camera.rig_from_camera;
  const Eigen::Matrix3d camera_from_world = world_from_camera.rotation.transpose();
  // A plane point O + u a + v b seen from camera centre C: camera_from_world (O - C + u a + v b).
  Eigen::Matrix3d m;
  m.col(0) = camera_from_world * canvas.plane.u_axis;
  m.col(1) = camera_from_world * canvas.plane.v_axis;
  m.col(2) = camera_from_world * (canvas.plane.origin - world_from_camera.position);
  const Eigen::Matrix3d image_from_canvas = camera.K() * m * canvas.plane_from_canvas();
  Eigen::Matrix3d h = image_from_canvas.inverse();
  return h / h(2, 2);
}

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& p) {
  const Eigen::Vector3d q = h * p.homogeneous();
  return q.head<2>() / q.z();
}

bool IntersectPlane(const Camera& camera, const Pose& world_from_camera, const Plane& plane,
                    const Eigen::Vector2d& pixel, Eigen::Vector3d* point_in_world) {
  const Eigen::Vector3d dir = world_from_camera.rotation * camera.RayThroughPixel(pixel);
  const Eigen::Vector3d n = plane.normal();
  const double denom = n.dot(dir);
  if (std::abs(denom) < 1e-12) return false;
  const double t = n.dot(plane.origin - world_from_camera.position) / denom;
  if (t <= 0) return false;
  *point_in_world = world_from_camera.position + t * dir;
  return true;
}

}  // namespace soffit
