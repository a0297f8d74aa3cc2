// The Ceres cost functors of alignment, one struct per residual type.
//
// Rig pose parameter block (6 doubles), the same layout in every functor:
//   [0..2] w: a rotation vector (angle-axis, radians) applied on the left of a fixed reference
//          rotation R0 the caller keeps per instant:  world_from_rig.rotation = exp(w) * R0
//   [3..5] t: world_from_rig.position, metres
// Keeping R0 outside the block makes w small (the solver works near identity, away from the
// angle-axis singularity at pi), and lets the caller fold w into R0 between solves.
//
// An observation is a ray of a camera on the rig. Callers precompute, per observation and
// from R0, the two constant vectors that place it in the world:
//   d0 = R0 * rig_from_camera.rotation * K^-1 (x, y, 1)   direction of the ray
//   c0 = R0 * rig_from_camera.position                     camera centre offset
// so that the ray is  centre = t + exp(w) c0,  direction = exp(w) d0.  The rig's cameras
// thereby share one pose per instant: the rig constraint holds exactly.
//
// Residuals are in canvas pixels (metres / GSD) so that one loss scale fits every term;
// priors are in sigmas. Each functor's test checks its analytic (autodiff) Jacobian against
// numeric differentiation (tests/engine/align/cost_functions_test.cpp).
// Thread safety: plain values; Ceres evaluates them concurrently.
#pragma once

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Core>

#include "io/survey.h"

namespace soffit {

// The canvas plane as the functors need it: canvas pixel = ((X - o) . u, (X - o) . v) / gsd
// with the plane's origin shifted to the canvas's (u_min, v_min) corner.
struct PlaneFrame {
  Eigen::Vector3d origin;  // world point of canvas pixel (0, 0)
  Eigen::Vector3d u_axis;
  Eigen::Vector3d v_axis;
  Eigen::Vector3d normal;
  double gsd_m = 0.0005;

  static PlaneFrame Of(const Plane& plane, double u_min, double v_min, double gsd_m);
};

namespace align_internal {

// Where the ray (centre, direction) meets the plane, in canvas pixels.
template <typename T>
void RayToCanvas(const PlaneFrame& plane, const T centre[3], const T direction[3], T canvas[2]) {
  T num = T(0), den = T(0);
  for (int i = 0; i < 3; ++i) {
    num += (T(plane.origin[i]) - centre[i]) * T(plane.normal[i]);
    den += direction[i] * T(plane.normal[i]);
  }
  const T s = num / den;
  T du = T(0), dv = T(0);
  for (int i = 0; i < 3; ++i) {
    const T rel = centre[i] + s * direction[i] - T(plane.origin[i]);
    du += rel * T(plane.u_axis[i]);
    dv += rel * T(plane.v_axis[i]);
  }
  canvas[0] = du / T(plane.gsd_m);
  canvas[1] = dv / T(plane.gsd_m);
}

// The ray of an observation under a rig pose block, then its canvas point.
template <typename T>
void ObservationToCanvas(const PlaneFrame& plane, const T* pose, const Eigen::Vector3d& d0,
                         const Eigen::Vector3d& c0, T canvas[2]) {
  const T d0t[3] = {T(d0[0]), T(d0[1]), T(d0[2])};
  const T c0t[3] = {T(c0[0]), T(c0[1]), T(c0[2])};
  T direction[3], offset[3];
  ceres::AngleAxisRotatePoint(pose, d0t, direction);
  ceres::AngleAxisRotatePoint(pose, c0t, offset);
  const T centre[3] = {pose[3] + offset[0], pose[4] + offset[1], pose[5] + offset[2]};
  RayToCanvas(plane, centre, direction, canvas);
}

}  // namespace align_internal

// The plane costs below borrow their PlaneFrame: it must outlive the cost (in PoseGraph, the
// graph's own plane; in a test, a local of the test). A global problem has one point-pair
// cost per match point, half a million on the large preset, so a copy of the plane in each
// (104 bytes) would be a fifth of the problem's memory.
//
// A point match between images of two different instants: both rays meet the plane at the
// same surface point. Residual (2): canvas point of A minus canvas point of B, pixels.
// Parameter blocks: [0] rig pose of A's instant (6), [1] rig pose of B's instant (6).
struct PointPairCost {
  PointPairCost(const PlaneFrame& plane, const Eigen::Vector3d& d0_a, const Eigen::Vector3d& c0_a,
                const Eigen::Vector3d& d0_b, const Eigen::Vector3d& c0_b)
      : plane_(&plane), d0_a_(d0_a), c0_a_(c0_a), d0_b_(d0_b), c0_b_(c0_b) {}

  template <typename T>
  bool operator()(const T* pose_a, const T* pose_b, T* residual) const {
    T pa[2], pb[2];
    align_internal::ObservationToCanvas(*plane_, pose_a, d0_a_, c0_a_, pa);
    align_internal::ObservationToCanvas(*plane_, pose_b, d0_b_, c0_b_, pb);
    residual[0] = pa[0] - pb[0];
    residual[1] = pa[1] - pb[1];
    return true;
  }

  static ceres::CostFunction* Create(const PlaneFrame& plane, const Eigen::Vector3d& d0_a,
                                     const Eigen::Vector3d& c0_a, const Eigen::Vector3d& d0_b,
                                     const Eigen::Vector3d& c0_b) {
    return new ceres::AutoDiffCostFunction<PointPairCost, 2, 6, 6>(
        new PointPairCost(plane, d0_a, c0_a, d0_b, c0_b));
  }

 private:
  const PlaneFrame* plane_;  // borrowed (see the note above PointPairCost)
  Eigen::Vector3d d0_a_, c0_a_, d0_b_, c0_b_;
};

// The same for two cameras of one instant (a rig pair): Ceres cannot take one parameter block
// twice in a residual, so this variant has a single block.
// Parameter blocks: [0] the instant's rig pose (6).
struct RigPointPairCost {
  RigPointPairCost(const PlaneFrame& plane, const Eigen::Vector3d& d0_a,
                   const Eigen::Vector3d& c0_a, const Eigen::Vector3d& d0_b,
                   const Eigen::Vector3d& c0_b)
      : plane_(&plane), d0_a_(d0_a), c0_a_(c0_a), d0_b_(d0_b), c0_b_(c0_b) {}

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    T pa[2], pb[2];
    align_internal::ObservationToCanvas(*plane_, pose, d0_a_, c0_a_, pa);
    align_internal::ObservationToCanvas(*plane_, pose, d0_b_, c0_b_, pb);
    residual[0] = pa[0] - pb[0];
    residual[1] = pa[1] - pb[1];
    return true;
  }

  static ceres::CostFunction* Create(const PlaneFrame& plane, const Eigen::Vector3d& d0_a,
                                     const Eigen::Vector3d& c0_a, const Eigen::Vector3d& d0_b,
                                     const Eigen::Vector3d& c0_b) {
    return new ceres::AutoDiffCostFunction<RigPointPairCost, 2, 6>(
        new RigPointPairCost(plane, d0_a, c0_a, d0_b, c0_b));
  }

 private:
  const PlaneFrame* plane_;  // borrowed (see the note above PointPairCost)
  Eigen::Vector3d d0_a_, c0_a_, d0_b_, c0_b_;
};

// The rough pose from GNSS/odometry with its standard deviations. Residual (6), in sigmas:
//   [0..2] the rotation vector of world_from_rig * rough^-1, per world axis / sigma (radians)
//   [3..5] (position - rough position) / sigma (metres)
// `r0_times_rough_inverse` = R0 * rough.rotation^T (constant), so the rotation error is
// log(exp(w) * R0 * rough^T). Parameter blocks: [0] rig pose (6).
struct PosePriorCost {
  PosePriorCost(const Eigen::Matrix3d& r0_times_rough_inverse,
                const Eigen::Vector3d& rough_position, const Eigen::Vector3d& sigma_rotation_rad,
                const Eigen::Vector3d& sigma_position_m)
      : m_(r0_times_rough_inverse),
        rough_position_(rough_position),
        sigma_rotation_(sigma_rotation_rad),
        sigma_position_(sigma_position_m) {}

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    T exp_w[9];  // column-major
    ceres::AngleAxisToRotationMatrix(pose, exp_w);
    // error = exp_w * M, column-major as Ceres wants it.
    T error[9];
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) {
        T sum = T(0);
        for (int k = 0; k < 3; ++k) sum += exp_w[k * 3 + r] * T(m_(k, c));
        error[c * 3 + r] = sum;
      }
    }
    T rotation_vector[3];
    ceres::RotationMatrixToAngleAxis(error, rotation_vector);
    for (int i = 0; i < 3; ++i) {
      residual[i] = rotation_vector[i] / T(sigma_rotation_[i]);
      residual[3 + i] = (pose[3 + i] - T(rough_position_[i])) / T(sigma_position_[i]);
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Matrix3d& r0_times_rough_inverse,
                                     const Eigen::Vector3d& rough_position,
                                     const Eigen::Vector3d& sigma_rotation_rad,
                                     const Eigen::Vector3d& sigma_position_m) {
    return new ceres::AutoDiffCostFunction<PosePriorCost, 6, 6>(new PosePriorCost(
        r0_times_rough_inverse, rough_position, sigma_rotation_rad, sigma_position_m));
  }

 private:
  Eigen::Matrix3d m_;
  Eigen::Vector3d rough_position_, sigma_rotation_, sigma_position_;
};

// One sample of a structure line as the image shows it, back-projected onto the plane. The
// residual (1) is its signed distance, in canvas pixels, from the 3D line measured in the
// plane across the line (along unit(normal x line direction)). A structure line on the
// surface (a bevel edge, a joint) then pulls each image across the line, which is the
// direction point matches along a strip constrain worst.
// Parameter blocks: [0] rig pose (6).
struct LineSampleCost {
  LineSampleCost(const PlaneFrame& plane, const Eigen::Vector3d& d0, const Eigen::Vector3d& c0,
                 const Eigen::Vector3d& line_point, const Eigen::Vector3d& line_direction)
      : plane_(&plane), d0_(d0), c0_(c0) {
    // The line as canvas pixels: a point on it and the unit normal across it, both in the
    // canvas frame, so the residual is a dot product.
    const Eigen::Vector3d rel = line_point - plane.origin;
    line_point_canvas_ = Eigen::Vector2d(rel.dot(plane.u_axis), rel.dot(plane.v_axis)) /
                         plane.gsd_m;
    const Eigen::Vector2d dir(line_direction.dot(plane.u_axis), line_direction.dot(plane.v_axis));
    across_ = Eigen::Vector2d(-dir.y(), dir.x()).normalized();
  }

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    T p[2];
    align_internal::ObservationToCanvas(*plane_, pose, d0_, c0_, p);
    residual[0] = (p[0] - T(line_point_canvas_[0])) * T(across_[0]) +
                  (p[1] - T(line_point_canvas_[1])) * T(across_[1]);
    return true;
  }

  static ceres::CostFunction* Create(const PlaneFrame& plane, const Eigen::Vector3d& d0,
                                     const Eigen::Vector3d& c0, const Eigen::Vector3d& line_point,
                                     const Eigen::Vector3d& line_direction) {
    return new ceres::AutoDiffCostFunction<LineSampleCost, 1, 6>(
        new LineSampleCost(plane, d0, c0, line_point, line_direction));
  }

 private:
  const PlaneFrame* plane_;  // borrowed (see the note above PointPairCost)
  Eigen::Vector3d d0_, c0_;
  Eigen::Vector2d line_point_canvas_, across_;
};

// A surveyed marker's observed centre against its known position on the plane. Residual (2):
// (observed canvas point - known canvas point) / sigma, sigma in canvas pixels.
// Parameter blocks: [0] rig pose (6).
struct MarkerCost {
  MarkerCost(const PlaneFrame& plane, const Eigen::Vector3d& d0, const Eigen::Vector3d& c0,
             const Eigen::Vector3d& marker_position, double sigma_px)
      : plane_(&plane), d0_(d0), c0_(c0), sigma_px_(sigma_px) {
    const Eigen::Vector3d rel = marker_position - plane.origin;
    marker_canvas_ = Eigen::Vector2d(rel.dot(plane.u_axis), rel.dot(plane.v_axis)) / plane.gsd_m;
  }

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    T p[2];
    align_internal::ObservationToCanvas(*plane_, pose, d0_, c0_, p);
    residual[0] = (p[0] - T(marker_canvas_[0])) / T(sigma_px_);
    residual[1] = (p[1] - T(marker_canvas_[1])) / T(sigma_px_);
    return true;
  }

  static ceres::CostFunction* Create(const PlaneFrame& plane, const Eigen::Vector3d& d0,
                                     const Eigen::Vector3d& c0,
                                     const Eigen::Vector3d& marker_position, double sigma_px) {
    return new ceres::AutoDiffCostFunction<MarkerCost, 2, 6>(
        new MarkerCost(plane, d0, c0, marker_position, sigma_px));
  }

 private:
  const PlaneFrame* plane_;  // borrowed (see the note above PointPairCost)
  Eigen::Vector3d d0_, c0_;
  Eigen::Vector2d marker_canvas_;
  double sigma_px_;
};

// Pose-less input: each image has a homography canvas_from_image, 8 parameters with h22 = 1:
//   [0..7] h00 h01 h02 h10 h11 h12 h20 h21 (row-major).
namespace align_internal {
template <typename T>
void ApplyHomography8(const T* h, const Eigen::Vector2d& p, T out[2]) {
  const T x = T(p.x()), y = T(p.y());
  const T w = h[6] * x + h[7] * y + T(1);
  out[0] = (h[0] * x + h[1] * y + h[2]) / w;
  out[1] = (h[3] * x + h[4] * y + h[5]) / w;
}
}  // namespace align_internal

// A point match under two homographies. Residual (2): canvas point of A minus that of B.
// Parameter blocks: [0] A's homography (8), [1] B's homography (8).
struct HomographyPointPairCost {
  HomographyPointPairCost(const Eigen::Vector2d& point_in_a, const Eigen::Vector2d& point_in_b)
      : point_in_a_(point_in_a), point_in_b_(point_in_b) {}

  template <typename T>
  bool operator()(const T* h_a, const T* h_b, T* residual) const {
    T pa[2], pb[2];
    align_internal::ApplyHomography8(h_a, point_in_a_, pa);
    align_internal::ApplyHomography8(h_b, point_in_b_, pb);
    residual[0] = pa[0] - pb[0];
    residual[1] = pa[1] - pb[1];
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& point_in_a,
                                     const Eigen::Vector2d& point_in_b) {
    return new ceres::AutoDiffCostFunction<HomographyPointPairCost, 2, 8, 8>(
        new HomographyPointPairCost(point_in_a, point_in_b));
  }

 private:
  Eigen::Vector2d point_in_a_, point_in_b_;
};

// The crack-detection paper's distortion term (its Eq. 5): H applied to the directions
// (1, 0, 0) and (0, 1, 0) should give them back, scaled by the canvas-per-image scale `scale`,
// so a chain of homographies cannot shear, stretch or fan out. Residual (6), weighted by
// sqrt(alpha) (Eq. 6) and, for the two perspective entries, by `perspective_weight` pixels
// (h20 and h21 are per-pixel quantities; the weight brings them to the scale of the others):
//   [0..2] H e1 - scale e1 = (h00 - scale, h10, h20 * perspective_weight)
//   [3..5] H e2 - scale e2 = (h01, h11 - scale, h21 * perspective_weight)
// Parameter blocks: [0] the image's homography (8).
// Taken about pixel (0, 0), it reads a tilted frame's perspective as shear and stretch, and
// it pulls every frame to the same scale; the aligner uses HomographyFramePriorCost instead.
struct HomographyDistortionCost {
  HomographyDistortionCost(double alpha, double scale, double perspective_weight)
      : weight_(std::sqrt(alpha)), scale_(scale), perspective_weight_(perspective_weight) {}

  template <typename T>
  bool operator()(const T* h, T* residual) const {
    const T w(weight_), s(scale_), pw(perspective_weight_);
    residual[0] = w * (h[0] - s);
    residual[1] = w * h[3];
    residual[2] = w * h[6] * pw;
    residual[3] = w * h[1];
    residual[4] = w * (h[4] - s);
    residual[5] = w * h[7] * pw;
    return true;
  }

  static ceres::CostFunction* Create(double alpha, double scale, double perspective_weight) {
    return new ceres::AutoDiffCostFunction<HomographyDistortionCost, 6, 8>(
        new HomographyDistortionCost(alpha, scale, perspective_weight));
  }

 private:
  double weight_, scale_, perspective_weight_;
};

// The part of a homography that no camera moving parallel to a flat surface produces: shear,
// unequal axis scales and perspective. Residual (4), weighted by sqrt(beta):
//   [0] h00 - h11   [1] h01 + h10   [2] h20 * perspective_weight   [3] h21 * perspective_weight
// Unlike the distortion term it leaves each frame's scale and rotation free (a frame taken
// from a little higher or turned a little is still a similarity), so it can be weighted far
// more heavily without pulling true frames off the matches. Parameter blocks: [0] (8).
// Like the distortion term it is taken about pixel (0, 0) and forbids the perspective that a
// tilted camera does produce; the aligner uses HomographyFramePriorCost instead.
struct HomographyShapeCost {
  HomographyShapeCost(double beta, double perspective_weight)
      : weight_(std::sqrt(beta)), perspective_weight_(perspective_weight) {}

  template <typename T>
  bool operator()(const T* h, T* residual) const {
    const T w(weight_), pw(perspective_weight_);
    residual[0] = w * (h[0] - h[4]);
    residual[1] = w * (h[1] + h[3]);
    residual[2] = w * h[6] * pw;
    residual[3] = w * h[7] * pw;
    return true;
  }

  static ceres::CostFunction* Create(double beta, double perspective_weight) {
    return new ceres::AutoDiffCostFunction<HomographyShapeCost, 4, 8>(
        new HomographyShapeCost(beta, perspective_weight));
  }

 private:
  double weight_, perspective_weight_;
};

namespace align_internal {
// The local linear map of a homography at image point `c`: H maps c + d to about
// H(c) + J d, with J = (A - t p^T) / w for the homography taken with its origin at c
// (A its upper-left 2x2 block, t its translation, p its perspective row, w its (2,2) entry).
// Also returns p / w, the perspective of the homography about c (per pixel).
template <typename T>
void CentredJacobian(const T* h, const Eigen::Vector2d& c, T jacobian[4], T perspective[2]) {
  const T cx(c.x()), cy(c.y());
  const T w = h[6] * cx + h[7] * cy + T(1);
  const T tx = (h[0] * cx + h[1] * cy + h[2]) / w;
  const T ty = (h[3] * cx + h[4] * cy + h[5]) / w;
  perspective[0] = h[6] / w;
  perspective[1] = h[7] / w;
  jacobian[0] = h[0] / w - tx * perspective[0];  // d canvas x / d image x
  jacobian[1] = h[1] / w - tx * perspective[1];  // d canvas x / d image y
  jacobian[2] = h[3] / w - ty * perspective[0];  // d canvas y / d image x
  jacobian[3] = h[4] / w - ty * perspective[1];  // d canvas y / d image y
}
}  // namespace align_internal

// What a pinhole camera looking nearly square-on at a plane allows its canvas_from_image
// homography, taken about the image centre `centre` (where the optical axis meets the image):
// a similarity there (any scale, any rotation: the camera's height and heading), up to
// second order in the tilt, times the camera's own pixel shape (its aspect fy/fx and skew,
// which every frame of that camera shares), and a perspective of tilt / focal length. The
// shear and aspect of the local map at the centre, less the camera's, are therefore held
// tightly (`sigma_shape`, dimensionless; a 2 degree tilt makes 6e-4), and the perspective
// only loosely (`sigma_perspective`, as the relative scale change it makes at `radius` pixels
// from the centre, e.g. the half diagonal: 0.05 is a tilt of about 4 degrees at a 64 degree
// field of view), since a tilted frame really has it. Unlike the distortion and shape terms
// above, which are taken about pixel (0, 0) and read a tilted frame's perspective as shear and
// stretch, this leaves every true frame of such a camera nearly free; across the whole canvas
// it still fixes the projective freedom that no match observes (the mean tilt), to zero.
// The camera's shape is a parameter, not zero: a camera whose fy/fx is 1.0005 (a real unit,
// or one of the synthetic rig's) makes every one of its frames 5 sigmas off a zero shape
// prior, and on a two-camera survey the solve bent the canvas to share that out.
// Residual (4), in sigmas, J and p as CentredJacobian gives them, s the camera's shape:
//   [0] (J00 - J11 - s0) / sigma_shape   [1] (J01 + J10 - s1) / sigma_shape
//   [2] p0 * radius / sigma_perspective   [3] p1 * radius / sigma_perspective
// Parameter blocks: [0] the image's homography (8), [1] its camera's shape (2): the aspect
// and skew its pixels give a similarity about the centre (J00 - J11 and J01 + J10).
struct HomographyFramePriorCost {
  HomographyFramePriorCost(const Eigen::Vector2d& centre, double radius, double sigma_shape,
                           double sigma_perspective)
      : centre_(centre),
        shape_weight_(1.0 / sigma_shape),
        perspective_weight_(radius / sigma_perspective) {}

  template <typename T>
  bool operator()(const T* h, const T* camera_shape, T* residual) const {
    T j[4], p[2];
    align_internal::CentredJacobian(h, centre_, j, p);
    residual[0] = T(shape_weight_) * (j[0] - j[3] - camera_shape[0]);
    residual[1] = T(shape_weight_) * (j[1] + j[2] - camera_shape[1]);
    residual[2] = T(perspective_weight_) * p[0];
    residual[3] = T(perspective_weight_) * p[1];
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& centre, double radius,
                                     double sigma_shape, double sigma_perspective) {
    return new ceres::AutoDiffCostFunction<HomographyFramePriorCost, 4, 8, 2>(
        new HomographyFramePriorCost(centre, radius, sigma_shape, sigma_perspective));
  }

 private:
  Eigen::Vector2d centre_;
  double shape_weight_, perspective_weight_;
};

// The canvas's scale and rotation, pinned on one image (the reference): its local map at
// `centre` is a rotation-free unit similarity plus whatever shape the frame has, so the canvas
// is in that image's pixel size and axes. The shape itself is left to the frame priors and the
// reference camera's shape, held at none: pinned here, on one frame, the canvas would take
// that frame's own second-order tilt as a stretch of the whole canvas. Residual (2):
//   [0] ((J00 + J11) / 2 - 1) / sigma   [1] ((J10 - J01) / 2) / sigma
// J row-major as CentredJacobian gives it. Parameter blocks: [0] (8).
struct HomographyCentreScaleRotationCost {
  HomographyCentreScaleRotationCost(const Eigen::Vector2d& centre, double sigma)
      : centre_(centre), weight_(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* h, T* residual) const {
    T j[4], p[2];
    align_internal::CentredJacobian(h, centre_, j, p);
    residual[0] = T(weight_) * (T(0.5) * (j[0] + j[3]) - T(1));
    residual[1] = T(weight_) * (T(0.5) * (j[2] - j[1]));
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& centre, double sigma) {
    return new ceres::AutoDiffCostFunction<HomographyCentreScaleRotationCost, 2, 8>(
        new HomographyCentreScaleRotationCost(centre, sigma));
  }

 private:
  Eigen::Vector2d centre_;
  double weight_;
};

// The same match, its residual divided by the homographies' mean local scale at the two
// points (the square root of the determinant of each one's local linear map, CentredJacobian),
// so that it is in image pixels, where the matcher's errors are. In canvas pixels, a solve
// with noisy matches gains by shrinking the canvas away from the one frame whose scale is
// held: the error is proportional to the canvas's scale, so the frames drift smaller along
// the strip (on two strips of 50 frames, the canvas came out 0.5% too small at 0.3 px of match
// noise and 1.6% at 0.5 px; tests/engine/align). In image pixels a change of the canvas's
// scale costs nothing and nothing drives it.
// Residual (2): (canvas point of A - canvas point of B) / mean local scale.
// Parameter blocks: [0] A's homography (8), [1] B's homography (8).
struct HomographyImagePointPairCost {
  HomographyImagePointPairCost(const Eigen::Vector2d& point_in_a, const Eigen::Vector2d& point_in_b)
      : point_in_a_(point_in_a), point_in_b_(point_in_b) {}

  template <typename T>
  bool operator()(const T* h_a, const T* h_b, T* residual) const {
    T pa[2], pb[2], ja[4], jb[4], unused[2];
    align_internal::ApplyHomography8(h_a, point_in_a_, pa);
    align_internal::ApplyHomography8(h_b, point_in_b_, pb);
    align_internal::CentredJacobian(h_a, point_in_a_, ja, unused);
    align_internal::CentredJacobian(h_b, point_in_b_, jb, unused);
    using std::abs;
    using std::sqrt;
    const T scale = T(0.5) * (sqrt(abs(ja[0] * ja[3] - ja[1] * ja[2])) +
                              sqrt(abs(jb[0] * jb[3] - jb[1] * jb[2])));
    residual[0] = (pa[0] - pb[0]) / scale;
    residual[1] = (pa[1] - pb[1]) / scale;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& point_in_a,
                                     const Eigen::Vector2d& point_in_b) {
    return new ceres::AutoDiffCostFunction<HomographyImagePointPairCost, 2, 8, 8>(
        new HomographyImagePointPairCost(point_in_a, point_in_b));
  }

 private:
  Eigen::Vector2d point_in_a_, point_in_b_;
};

// Pose-less input with lens estimation: radial distortion per camera.
// Lens parameter block (4), the same layout in every functor:
//   [0] k1  [1] k2   of Camera's radial model (Camera::Distort) in the radius normalised by
//                    `RadialLensFrame::radius`: recorded rho_d = rho_u (1 + k1 rho_u^2 +
//                    k2 rho_u^4), rho = |pixel - distortion centre| / radius
//   [2] dx  [3] dy   the distortion centre's offset from `RadialLensFrame::centre`, pixels
// The folder form knows no focal length; the half diagonal as the radius keeps k1 and k2 of
// order 0.1 (a lens with k1 = -0.08 at focal f reads -0.08 (radius / f)^2), so their steps
// are commensurate with the homographies'. The centre is free because a real lens's
// principal point is off the image centre by pixels (the synthetic demo cameras': up to
// 0.4% of the frame), and with k1 = -0.08 an offset of 7 px bent the pose-less demo canvas by a
// 3 px median where the true centre gave 0.3 px (docs/alignment.md).
struct RadialLensFrame {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  // the distortion centre, pixels
  double radius = 1;                                 // pixels
};

namespace align_internal {
// A recorded pixel, undistorted by the lens block: rho_u solved from rho_d by Newton steps
// from rho_u = rho_d. Within the frame (rho_d <= 1) and for |k1|, |k2| below about 0.3 the
// radial map is monotonic and six steps reach rounding; on Jets the steps carry the
// derivative of the solution along (at the converged point it is the implicit one).
template <typename T>
void UndistortRadial(const T* lens, const RadialLensFrame& frame, const Eigen::Vector2d& p,
                     T out[2]) {
  const T cx = T(frame.centre.x()) + lens[2], cy = T(frame.centre.y()) + lens[3];
  const T dx = (T(p.x()) - cx) / T(frame.radius);
  const T dy = (T(p.y()) - cy) / T(frame.radius);
  using std::sqrt;
  const T rho_d2 = dx * dx + dy * dy;
  // At the centre itself the lens moves nothing (and sqrt has no derivative).
  if (!(rho_d2 > T(1e-24))) {
    out[0] = T(p.x());
    out[1] = T(p.y());
    return;
  }
  const T rho_d = sqrt(rho_d2);
  T rho = rho_d;
  for (int step = 0; step < 6; ++step) {
    const T r2 = rho * rho;
    const T f = rho * (T(1) + lens[0] * r2 + lens[1] * r2 * r2) - rho_d;
    const T df = T(1) + T(3) * lens[0] * r2 + T(5) * lens[1] * r2 * r2;
    rho = rho - f / df;
  }
  const T s = rho / rho_d;
  out[0] = cx + (T(p.x()) - cx) * s;
  out[1] = cy + (T(p.y()) - cy) * s;
}

template <typename T>
void ApplyHomography8(const T* h, const T p[2], T out[2]) {
  const T w = h[6] * p[0] + h[7] * p[1] + T(1);
  out[0] = (h[0] * p[0] + h[1] * p[1] + h[2]) / w;
  out[1] = (h[3] * p[0] + h[4] * p[1] + h[5]) / w;
}

// HomographyImagePointPairCost's residual for points already undistorted (pa_u, pb_u); the
// local scales are taken at the recorded points, which the lens moves by far less than the
// perspective varies over (the scale only weights the residual).
template <typename T>
void LensPairResidual(const T* h_a, const T* h_b, const T pa_u[2], const T pb_u[2],
                      const Eigen::Vector2d& point_in_a, const Eigen::Vector2d& point_in_b,
                      T* residual) {
  T pa[2], pb[2], ja[4], jb[4], unused[2];
  ApplyHomography8(h_a, pa_u, pa);
  ApplyHomography8(h_b, pb_u, pb);
  CentredJacobian(h_a, point_in_a, ja, unused);
  CentredJacobian(h_b, point_in_b, jb, unused);
  using std::abs;
  using std::sqrt;
  const T scale = T(0.5) * (sqrt(abs(ja[0] * ja[3] - ja[1] * ja[2])) +
                            sqrt(abs(jb[0] * jb[3] - jb[1] * jb[2])));
  residual[0] = (pa[0] - pb[0]) / scale;
  residual[1] = (pa[1] - pb[1]) / scale;
}
}  // namespace align_internal

// HomographyImagePointPairCost for recorded (distorted) points of two images taken with one
// camera: both points are undistorted with the camera's lens block before their homographies
// map them. Residual (2), image pixels, as HomographyImagePointPairCost.
// Parameter blocks: [0] A's homography (8), [1] B's homography (8), [2] the lens (4).
struct HomographyLensPointPairCost {
  HomographyLensPointPairCost(const Eigen::Vector2d& point_in_a, const Eigen::Vector2d& point_in_b,
                              const RadialLensFrame& frame)
      : point_in_a_(point_in_a), point_in_b_(point_in_b), frame_(frame) {}

  template <typename T>
  bool operator()(const T* h_a, const T* h_b, const T* lens, T* residual) const {
    T pa[2], pb[2];
    align_internal::UndistortRadial(lens, frame_, point_in_a_, pa);
    align_internal::UndistortRadial(lens, frame_, point_in_b_, pb);
    align_internal::LensPairResidual(h_a, h_b, pa, pb, point_in_a_, point_in_b_, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& point_in_a,
                                     const Eigen::Vector2d& point_in_b,
                                     const RadialLensFrame& frame) {
    return new ceres::AutoDiffCostFunction<HomographyLensPointPairCost, 2, 8, 8, 4>(
        new HomographyLensPointPairCost(point_in_a, point_in_b, frame));
  }

 private:
  Eigen::Vector2d point_in_a_, point_in_b_;
  RadialLensFrame frame_;
};

// The same for images of two different cameras (Ceres cannot take one block twice, so the
// one-camera case above is its own struct).
// Parameter blocks: [0] A's homography (8), [1] B's homography (8), [2] A's lens (4),
// [3] B's lens (4).
struct HomographyTwoLensPointPairCost {
  HomographyTwoLensPointPairCost(const Eigen::Vector2d& point_in_a,
                                 const Eigen::Vector2d& point_in_b,
                                 const RadialLensFrame& frame_a, const RadialLensFrame& frame_b)
      : point_in_a_(point_in_a), point_in_b_(point_in_b), frame_a_(frame_a), frame_b_(frame_b) {}

  template <typename T>
  bool operator()(const T* h_a, const T* h_b, const T* lens_a, const T* lens_b,
                  T* residual) const {
    T pa[2], pb[2];
    align_internal::UndistortRadial(lens_a, frame_a_, point_in_a_, pa);
    align_internal::UndistortRadial(lens_b, frame_b_, point_in_b_, pb);
    align_internal::LensPairResidual(h_a, h_b, pa, pb, point_in_a_, point_in_b_, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& point_in_a,
                                     const Eigen::Vector2d& point_in_b,
                                     const RadialLensFrame& frame_a,
                                     const RadialLensFrame& frame_b) {
    return new ceres::AutoDiffCostFunction<HomographyTwoLensPointPairCost, 2, 8, 8, 4, 4>(
        new HomographyTwoLensPointPairCost(point_in_a, point_in_b, frame_a, frame_b));
  }

 private:
  Eigen::Vector2d point_in_a_, point_in_b_;
  RadialLensFrame frame_a_, frame_b_;
};

// Where a lens's distortion centre may lie: near the image centre, by `sigma_px`. With little
// distortion the matches barely see the centre (with none, not at all), and this keeps it from
// wandering. Residual (2): the offset / sigma_px. Parameter blocks: [0] the lens (4).
struct LensCentrePriorCost {
  explicit LensCentrePriorCost(double sigma_px) : sigma_px_(sigma_px) {}

  template <typename T>
  bool operator()(const T* lens, T* residual) const {
    residual[0] = lens[2] / T(sigma_px_);
    residual[1] = lens[3] / T(sigma_px_);
    return true;
  }

  static ceres::CostFunction* Create(double sigma_px) {
    return new ceres::AutoDiffCostFunction<LensCentrePriorCost, 2, 4>(
        new LensCentrePriorCost(sigma_px));
  }

 private:
  double sigma_px_;
};

}  // namespace soffit
