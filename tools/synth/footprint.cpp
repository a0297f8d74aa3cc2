#include "tools/synth/footprint.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "io/canvas.h"

namespace soffit {
namespace {

// Squared normalised radius where radial distortion folds back (d r_d / d r = 0), beyond
// which Project() would map far-away points into the frame; infinity if it never folds.
double FoldRadius2(const Camera& c) {
  // 1 + 3 k1 s + 5 k2 s^2 = 0 with s = r^2.
  const double a = 5 * c.k2, b = 3 * c.k1;
  double best = std::numeric_limits<double>::infinity();
  if (std::abs(a) < 1e-15) {
    if (b < 0) best = -1.0 / b;
    return best;
  }
  const double disc = b * b - 4 * a;
  if (disc < 0) return best;
  for (double s : {(-b - std::sqrt(disc)) / (2 * a), (-b + std::sqrt(disc)) / (2 * a)}) {
    if (s > 0) best = std::min(best, s);
  }
  return best;
}

}  // namespace

std::vector<Eigen::Vector2d> FootprintOutline(const Camera& camera, const Pose& world_from_camera,
                                              const Plane& plane, int samples_per_side) {
  const double w = camera.width - 1, h = camera.height - 1;
  const Eigen::Vector2d corners[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  std::vector<Eigen::Vector2d> outline;
  for (int side = 0; side < 4; ++side) {
    const Eigen::Vector2d a = corners[side], b = corners[(side + 1) % 4];
    for (int i = 0; i < samples_per_side; ++i) {
      const Eigen::Vector2d pixel = a + (b - a) * (static_cast<double>(i) / samples_per_side);
      Eigen::Vector3d p;
      if (!IntersectPlane(camera, world_from_camera, plane, pixel, &p)) return {};
      outline.push_back(plane.UvOf(p));
    }
  }
  return outline;
}

bool FrameSees(const Camera& camera, const Pose& world_from_camera,
               const Eigen::Vector3d& p_in_world) {
  const Eigen::Vector3d p = world_from_camera.Inverse().Apply(p_in_world);
  if (p.z() <= 0) return false;
  if ((p.head<2>() / p.z()).squaredNorm() >= FoldRadius2(camera)) return false;
  const Eigen::Vector2d px = camera.Project(p);
  return px.x() >= -0.5 && px.y() >= -0.5 && px.x() <= camera.width - 0.5 &&
         px.y() <= camera.height - 0.5;
}

double FootprintOverlap(const Camera& camera_a, const Pose& world_from_camera_a,
                        const Camera& camera_b, const Pose& world_from_camera_b, const Plane& plane,
                        int grid) {
  const std::vector<Eigen::Vector2d> outline =
      FootprintOutline(camera_a, world_from_camera_a, plane);
  if (outline.empty()) return 0;
  Eigen::Vector2d lo = outline[0], hi = outline[0];
  for (const auto& p : outline) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  int in_a = 0, in_both = 0;
  for (int j = 0; j < grid; ++j) {
    for (int i = 0; i < grid; ++i) {
      const double u = lo.x() + (hi.x() - lo.x()) * (i + 0.5) / grid;
      const double v = lo.y() + (hi.y() - lo.y()) * (j + 0.5) / grid;
      const Eigen::Vector3d p = plane.PointAt(u, v);
      if (!FrameSees(camera_a, world_from_camera_a, p)) continue;
      ++in_a;
      if (FrameSees(camera_b, world_from_camera_b, p)) ++in_both;
    }
  }
  return in_a > 0 ? static_cast<double>(in_both) / in_a : 0.0;
}

}  // namespace soffit
