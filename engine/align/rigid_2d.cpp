#include "engine/align/rigid_2d.h"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace soffit {
namespace {

Rigid2d FitAll(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& dst,
               const std::vector<char>& use) {
  Rigid2d r;
  Eigen::Vector2d ms = Eigen::Vector2d::Zero(), md = Eigen::Vector2d::Zero();
  int n = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    if (!use[i]) continue;
    ms += src[i];
    md += dst[i];
    ++n;
  }
  if (n < 2) return r;
  ms /= n;
  md /= n;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    if (use[i]) cov += (dst[i] - md) * (src[i] - ms).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix2d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix2d d = Eigen::Matrix2d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(1, 1) = -1;
  r.rotation = svd.matrixU() * d * svd.matrixV().transpose();
  r.translation = md - r.rotation * ms;
  r.inliers = n;
  double sum = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    if (use[i]) sum += (r.Apply(src[i]) - dst[i]).squaredNorm();
  }
  r.rms = std::sqrt(sum / n);
  return r;
}

}  // namespace

Rigid2d FitRigid2d(const std::vector<Eigen::Vector2d>& src,
                   const std::vector<Eigen::Vector2d>& dst, bool robust, double min_threshold) {
  std::vector<char> use(std::min(src.size(), dst.size()), 1);
  Rigid2d r = FitAll(src, dst, use);
  if (!robust || r.inliers < 2) return r;
  for (int round = 0; round < 4; ++round) {
    std::vector<double> residuals(use.size());
    for (size_t i = 0; i < use.size(); ++i) residuals[i] = (r.Apply(src[i]) - dst[i]).norm();
    std::vector<double> sorted = residuals;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double threshold = std::max(min_threshold, 3.0 * sorted[sorted.size() / 2]);
    bool changed = false;
    for (size_t i = 0; i < use.size(); ++i) {
      const char keep = residuals[i] <= threshold;
      changed |= keep != use[i];
      use[i] = keep;
    }
    if (!changed) break;
    const Rigid2d next = FitAll(src, dst, use);
    if (next.inliers < 2) break;
    r = next;
  }
  return r;
}

}  // namespace soffit
