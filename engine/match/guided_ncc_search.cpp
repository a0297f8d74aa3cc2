#include "engine/match/guided_ncc_search.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <optional>

#include <tbb/parallel_for.h>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/check.h"

namespace soffit {
namespace {

// Bilinear sample; the caller guarantees 0 <= x <= w - 1 and 0 <= y <= h - 1.
float Bilinear(const GrayImage& image, double x, double y) {
  const int x0 = std::min(static_cast<int>(x), image.width() - 2);
  const int y0 = std::min(static_cast<int>(y), image.height() - 2);
  const double fx = x - x0, fy = y - y0;
  const uint8_t* r0 = image.data() + static_cast<size_t>(y0) * image.width() + x0;
  const uint8_t* r1 = r0 + image.width();
  const double top = r0[0] + fx * (r0[1] - r0[0]);
  const double bottom = r1[0] + fx * (r1[1] - r1[0]);
  return static_cast<float>(top + fy * (bottom - top));
}

// Vertex offset of the parabola through (-1, l), (0, c), (1, r); nullopt when not a peak.
std::optional<double> ParabolaPeak(float l, float c, float r) {
  const double denom = static_cast<double>(l) - 2.0 * c + r;
  if (!(denom < 0)) return std::nullopt;
  const double d = 0.5 * (static_cast<double>(l) - r) / denom;
  if (std::abs(d) > 0.5) return std::nullopt;
  return d;
}

// The highest local maximum of `score` farther than `exclusion` (Chebyshev) from `best_at`;
// -1 when there is none. Only local maxima count, so the main peak's own flanks do not.
float SecondPeak(const cv::Mat& score, cv::Point best_at, int exclusion) {
  float second = -1;
  for (int y = 1; y + 1 < score.rows; ++y) {
    const float* up = score.ptr<float>(y - 1);
    const float* row = score.ptr<float>(y);
    const float* down = score.ptr<float>(y + 1);
    for (int x = 1; x + 1 < score.cols; ++x) {
      const float v = row[x];
      if (v <= second) continue;
      if (std::abs(x - best_at.x) <= exclusion && std::abs(y - best_at.y) <= exclusion) continue;
      if (v < row[x - 1] || v < row[x + 1] || v < up[x - 1] || v < up[x] || v < up[x + 1] ||
          v < down[x - 1] || v < down[x] || v < down[x + 1]) {
        continue;
      }
      second = v;
    }
  }
  return second;
}

std::optional<GuidedMatch> SearchOne(const GrayImage& src, const GrayImage& dst,
                                     const Eigen::Matrix3d& dst_from_src,
                                     const Eigen::Matrix3d& src_from_dst, const Eigen::Vector2d& p,
                                     const GuidedSearchParams& params, bool* candidate) {
  *candidate = false;
  const Eigen::Vector3d q = dst_from_src * p.homogeneous();
  if (!(q.z() > 1e-12)) return std::nullopt;
  const Eigen::Vector2d c = q.hnormalized();
  if (!(c.x() >= 0 && c.y() >= 0 && c.x() <= dst.width() - 1 && c.y() <= dst.height() - 1)) {
    return std::nullopt;
  }
  *candidate = true;
  const int half = params.patch_size / 2;
  const int n = params.patch_size;

  // Template: src resampled on the dst pixel grid centred at the prediction c.
  cv::Mat templ(n, n, CV_32F);
  double sum = 0, sum2 = 0;
  for (int dy = -half; dy <= half; ++dy) {
    float* row = templ.ptr<float>(dy + half);
    for (int dx = -half; dx <= half; ++dx) {
      const Eigen::Vector3d s = src_from_dst * Eigen::Vector3d(c.x() + dx, c.y() + dy, 1.0);
      if (!(s.z() > 1e-12)) return std::nullopt;
      const double sx = s.x() / s.z(), sy = s.y() / s.z();
      if (!(sx >= 0 && sy >= 0 && sx <= src.width() - 1 && sy <= src.height() - 1)) {
        return std::nullopt;
      }
      const float v = Bilinear(src, sx, sy);
      row[dx + half] = v;
      sum += v;
      sum2 += static_cast<double>(v) * v;
    }
  }
  const double count = static_cast<double>(n) * n;
  const double variance = sum2 / count - (sum / count) * (sum / count);
  if (!(variance >= params.min_patch_contrast * params.min_patch_contrast)) return std::nullopt;

  // The template's centre sits at integer dst positions u = (wx0 + half + j, wy0 + half + i).
  const int cx = static_cast<int>(std::lround(c.x())), cy = static_cast<int>(std::lround(c.y()));
  const int wx0 = std::max(0, cx - params.radius - half);
  const int wy0 = std::max(0, cy - params.radius - half);
  const int wx1 = std::min(dst.width() - 1, cx + params.radius + half);
  const int wy1 = std::min(dst.height() - 1, cy + params.radius + half);
  if (wx1 - wx0 + 1 < n + 2 || wy1 - wy0 + 1 < n + 2) return std::nullopt;  // no 3x3 peak
  const cv::Mat dst_mat(dst.height(), dst.width(), CV_8UC1, const_cast<uint8_t*>(dst.data()));
  cv::Mat window;
  dst_mat(cv::Rect(wx0, wy0, wx1 - wx0 + 1, wy1 - wy0 + 1)).convertTo(window, CV_32F);
  cv::Mat score;
  cv::matchTemplate(window, templ, score, cv::TM_CCOEFF_NORMED);
  double best = 0;
  cv::Point at;
  cv::minMaxLoc(score, nullptr, &best, nullptr, &at);
  if (!(best >= params.min_ncc) || best > 1.0001) return std::nullopt;
  if (at.x == 0 || at.y == 0 || at.x == score.cols - 1 || at.y == score.rows - 1) {
    return std::nullopt;
  }
  const auto ox = ParabolaPeak(score.at<float>(at.y, at.x - 1), score.at<float>(at.y, at.x),
                               score.at<float>(at.y, at.x + 1));
  const auto oy = ParabolaPeak(score.at<float>(at.y - 1, at.x), score.at<float>(at.y, at.x),
                               score.at<float>(at.y + 1, at.x));
  if (!ox || !oy) return std::nullopt;
  if (params.min_margin > 0 && best - SecondPeak(score, at, half / 2 + 1) < params.min_margin) {
    return std::nullopt;  // another place in the window fits almost as well: ambiguous
  }

  GuidedMatch m;
  m.point_in_src = p;
  m.point_in_dst = Eigen::Vector2d(wx0 + half + at.x + *ox, wy0 + half + at.y + *oy);
  m.ncc = static_cast<float>(best);
  return m;
}

}  // namespace

GuidedSearchResult GuidedNccSearch(const GrayImage& src, const GrayImage& dst,
                                   const Eigen::Matrix3d& dst_from_src,
                                   const std::vector<Eigen::Vector2f>& corners_in_src,
                                   const GuidedSearchParams& params) {
  SOFFIT_CHECK(params.patch_size % 2 == 1 && params.patch_size >= 3,
               "patch size " << params.patch_size);
  SOFFIT_CHECK(params.radius >= 1, "radius " << params.radius);
  GuidedSearchResult result;
  if (src.width() < 2 || src.height() < 2 || dst.width() < params.patch_size + 2 ||
      dst.height() < params.patch_size + 2) {
    return result;
  }
  const Eigen::Matrix3d src_from_dst = dst_from_src.inverse();
  const int count = static_cast<int>(corners_in_src.size());
  std::vector<std::optional<GuidedMatch>> found(count);
  std::atomic<int> candidates{0};
  // Grains of 16 corners: one corner is ~10-50 us of work, too little to schedule alone.
  tbb::parallel_for(tbb::blocked_range<int>(0, count, 16), [&](const tbb::blocked_range<int>& r) {
    int local = 0;
    for (int i = r.begin(); i < r.end(); ++i) {
      bool candidate = false;
      found[i] = SearchOne(src, dst, dst_from_src, src_from_dst, corners_in_src[i].cast<double>(),
                           params, &candidate);
      local += candidate ? 1 : 0;
    }
    candidates.fetch_add(local, std::memory_order_relaxed);
  });
  result.candidates = candidates.load();
  for (auto& m : found) {
    if (m) result.matches.push_back(*m);
  }
  return result;
}

}  // namespace soffit
