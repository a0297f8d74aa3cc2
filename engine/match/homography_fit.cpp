#include "engine/match/homography_fit.h"

#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace soffit {
namespace {

Eigen::Matrix3d ToEigen(const cv::Mat& h) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = h.at<double>(r, c);
  }
  return m;
}

std::vector<cv::Point2d> ToCv(const std::vector<Eigen::Vector2d>& v,
                              const std::vector<int>* subset) {
  std::vector<cv::Point2d> out;
  if (subset == nullptr) {
    out.reserve(v.size());
    for (const auto& p : v) out.emplace_back(p.x(), p.y());
  } else {
    out.reserve(subset->size());
    for (int i : *subset) out.emplace_back(v[i].x(), v[i].y());
  }
  return out;
}

bool Normalise(Eigen::Matrix3d* h) {
  const double s = (*h)(2, 2);
  if (!std::isfinite(s) || std::abs(s) < 1e-12 || !h->allFinite()) return false;
  *h /= s;
  return h->allFinite();
}

}  // namespace

double TransferError(const Eigen::Matrix3d& dst_from_src, const Eigen::Vector2d& src,
                     const Eigen::Vector2d& dst) {
  const Eigen::Vector3d q = dst_from_src * src.homogeneous();
  if (!(q.z() > 1e-12)) return std::numeric_limits<double>::infinity();
  return (q.hnormalized() - dst).norm();
}

HomographyFit FitHomographyRansac(const std::vector<Eigen::Vector2d>& src,
                                  const std::vector<Eigen::Vector2d>& dst, double threshold_px,
                                  int max_iterations, double confidence) {
  HomographyFit fit;
  if (src.size() < 4 || src.size() != dst.size()) return fit;
  cv::Mat h;
  try {
    h = cv::findHomography(ToCv(src, nullptr), ToCv(dst, nullptr), cv::RANSAC, threshold_px,
                           cv::noArray(), max_iterations, confidence);
  } catch (const cv::Exception&) {
    return fit;  // degenerate input (all points collinear, say): no homography
  }
  if (h.empty()) return fit;
  Eigen::Matrix3d model = ToEigen(h);
  if (!Normalise(&model)) return fit;

  for (int round = 0; round < 3; ++round) {
    std::vector<int> inliers;
    for (int i = 0; i < static_cast<int>(src.size()); ++i) {
      if (TransferError(model, src[i], dst[i]) < threshold_px) inliers.push_back(i);
    }
    if (inliers.size() < 4) return fit;
    fit.inliers = std::move(inliers);
    if (round == 2) break;
    cv::Mat refit;
    try {
      refit = cv::findHomography(ToCv(src, &fit.inliers), ToCv(dst, &fit.inliers), 0);
    } catch (const cv::Exception&) {
      break;
    }
    if (refit.empty()) break;
    Eigen::Matrix3d next = ToEigen(refit);
    if (!Normalise(&next)) break;
    model = next;
  }
  double sum = 0;
  for (int i : fit.inliers) {
    const double e = TransferError(model, src[i], dst[i]);
    sum += e * e;
  }
  fit.rms_px = std::sqrt(sum / static_cast<double>(fit.inliers.size()));
  fit.dst_from_src = model;
  fit.ok = true;
  return fit;
}

bool IsPlausibleHomography(const Eigen::Matrix3d& dst_from_src, int src_width, int src_height,
                           double max_scale) {
  if (!dst_from_src.allFinite()) return false;
  const double w = src_width - 1.0, h = src_height - 1.0;
  const Eigen::Vector2d corners[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  Eigen::Vector2d mapped[4];
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d q = dst_from_src * corners[i].homogeneous();
    if (!(q.z() > 1e-12)) return false;  // the frame crosses the horizon
    mapped[i] = q.hnormalized();
  }
  // Same orientation at every corner (convex and not mirrored), like the source rectangle.
  double area2 = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d e0 = mapped[(i + 1) % 4] - mapped[i];
    const Eigen::Vector2d e1 = mapped[(i + 2) % 4] - mapped[(i + 1) % 4];
    if (e0.x() * e1.y() - e0.y() * e1.x() <= 0) return false;
    area2 += mapped[i].x() * mapped[(i + 1) % 4].y() - mapped[(i + 1) % 4].x() * mapped[i].y();
  }
  const double ratio = 0.5 * area2 / (w * h);
  return ratio > 1.0 / (max_scale * max_scale) && ratio < max_scale * max_scale;
}

}  // namespace soffit
