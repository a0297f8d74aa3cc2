// The Ceres cost functors of photometric estimation (engine/render/photometric.h), one struct
// per residual type. Residuals are in log units (0.01 = 1%), three per functor (R, G, B).
//
// Parameter blocks:
//   log gain of an image (3 doubles): [0] G_r, [1] G_g, [2] G_b, the log of its per-channel gain
//   flat field of a camera (3 doubles): [0] b1, [1] b2, [2] b3, log V(r) = b1 r^2 + b2 r^4 + b3 r^6
// An overlap point seen by images a and b at squared normalised radii ra2 and rb2 observes
//   obs_c = log I_a,c - log I_b,c
// and predicts (G_a,c - G_b,c) + log V_a(ra) - log V_b(rb). Ceres refuses one block twice in a
// residual, so two images of the same camera use SameCameraRatioCost (one flat-field block),
// images of different cameras CrossCameraRatioCost.
// Thread safety: plain values; Ceres evaluates them concurrently.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>

namespace soffit::photometric_internal {

template <typename T>
T LogVignetting(const T* b, double r2) {
  return r2 * (b[0] + r2 * (b[1] + r2 * b[2]));
}

// Two images of one camera: blocks (G_a, G_b, flat field).
struct SameCameraRatioCost {
  SameCameraRatioCost(const Eigen::Vector3d& obs, double ra2, double rb2)
      : obs_(obs), ra2_(ra2), rb2_(rb2) {}

  template <typename T>
  bool operator()(const T* ga, const T* gb, const T* b, T* residual) const {
    const T v = LogVignetting(b, ra2_) - LogVignetting(b, rb2_);
    for (int c = 0; c < 3; ++c) residual[c] = T(obs_[c]) - (ga[c] - gb[c]) - v;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& obs, double ra2, double rb2) {
    return new ceres::AutoDiffCostFunction<SameCameraRatioCost, 3, 3, 3, 3>(
        new SameCameraRatioCost(obs, ra2, rb2));
  }

  Eigen::Vector3d obs_;
  double ra2_, rb2_;
};

// Two images of different cameras: blocks (G_a, G_b, flat field of a's camera, of b's).
struct CrossCameraRatioCost {
  CrossCameraRatioCost(const Eigen::Vector3d& obs, double ra2, double rb2)
      : obs_(obs), ra2_(ra2), rb2_(rb2) {}

  template <typename T>
  bool operator()(const T* ga, const T* gb, const T* ba, const T* bb, T* residual) const {
    const T v = LogVignetting(ba, ra2_) - LogVignetting(bb, rb2_);
    for (int c = 0; c < 3; ++c) residual[c] = T(obs_[c]) - (ga[c] - gb[c]) - v;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& obs, double ra2, double rb2) {
    return new ceres::AutoDiffCostFunction<CrossCameraRatioCost, 3, 3, 3, 3, 3>(
        new CrossCameraRatioCost(obs, ra2, rb2));
  }

  Eigen::Vector3d obs_;
  double ra2_, rb2_;
};

// A weak prior pulling a 3-vector block (a log gain or a flat field) towards 0.
struct ZeroPriorCost {
  explicit ZeroPriorCost(double sigma) : inv_sigma_(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* x, T* residual) const {
    for (int c = 0; c < 3; ++c) residual[c] = x[c] * T(inv_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(double sigma) {
    return new ceres::AutoDiffCostFunction<ZeroPriorCost, 3, 3>(new ZeroPriorCost(sigma));
  }

  double inv_sigma_;
};

}  // namespace soffit::photometric_internal
