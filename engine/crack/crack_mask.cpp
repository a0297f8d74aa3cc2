#include "engine/crack/crack_mask.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace soffit {

Status CrackMaskOptions::Check() const {
  if (closing_radius_px < 0 || closing_radius_px > 16) {
    return Status::Invalid("closing radius: must lie in [0, 16] px");
  }
  if (min_component_px < 0 || min_component_px > 2000) {
    return Status::Invalid("minimum crack extent: must lie in [0, 2000] px");
  }
  return Status::Ok();
}

void DrawCrackSegment(const CrackSegment& s, float width_px, int64_t block_x, int64_t block_y,
                      int64_t win_x, int64_t win_y, uint8_t* window, int win_w, int win_h,
                      int64_t stride) {
  const float r = std::max(0.5f, 0.5f * width_px);
  // In block-local coordinates throughout, so the same pixels light up in any window.
  const int64_t lx0 = static_cast<int64_t>(std::floor(std::min(s.x0, s.x1) - r));
  const int64_t lx1 = static_cast<int64_t>(std::ceil(std::max(s.x0, s.x1) + r));
  const int64_t ly0 = static_cast<int64_t>(std::floor(std::min(s.y0, s.y1) - r));
  const int64_t ly1 = static_cast<int64_t>(std::ceil(std::max(s.y0, s.y1) + r));
  const float dx = s.x1 - s.x0, dy = s.y1 - s.y0;
  const float len2 = dx * dx + dy * dy;
  const float r2 = r * r;
  for (int64_t ly = ly0; ly <= ly1; ++ly) {
    const int64_t wy = block_y + ly - win_y;
    if (wy < 0 || wy >= win_h) continue;
    uint8_t* row = window + wy * stride;
    for (int64_t lx = lx0; lx <= lx1; ++lx) {
      const int64_t wx = block_x + lx - win_x;
      if (wx < 0 || wx >= win_w) continue;
      const float px = static_cast<float>(lx) - s.x0, py = static_cast<float>(ly) - s.y0;
      float t = len2 > 1e-12f ? (px * dx + py * dy) / len2 : 0.f;
      t = std::clamp(t, 0.f, 1.f);
      const float ex = px - t * dx, ey = py - t * dy;
      if (ex * ex + ey * ey <= r2) row[wx] = 255;
    }
  }
}

void CleanCrackMask(uint8_t* window, int w, int h, int64_t stride, const CrackMaskOptions& o,
                    WindowEdges edge) {
  cv::Mat m(h, w, CV_8U, window, static_cast<size_t>(stride));
  if (o.closing_radius_px > 0) {
    // A digital disc of radius r + 1/2 (OpenCV's 5x5 ellipse lacks the (1, 2) offsets and so
    // cannot bridge a gap between the ends of one-pixel lines).
    const int r = o.closing_radius_px, k = 2 * r + 1;
    cv::Mat disc(k, k, CV_8U);
    for (int y = -r; y <= r; ++y) {
      for (int x = -r; x <= r; ++x) {
        disc.at<uint8_t>(y + r, x + r) = (x * x + y * y) * 4 <= (2 * r + 1) * (2 * r + 1) ? 1 : 0;
      }
    }
    // Outside the window counts as background for the dilation and as crack for the erosion
    // (OpenCV's defaults), so nothing is eroded in from a window edge.
    cv::morphologyEx(m, m, cv::MORPH_CLOSE, disc);
  }
  if (o.min_component_px <= 0) return;
  // Only the part of the window the closing got exactly right is judged (see the header).
  const int band = 2 * o.closing_radius_px;
  const int vx0 = edge.left ? 0 : band, vy0 = edge.top ? 0 : band;
  const int vx1 = edge.right ? w : w - band, vy1 = edge.bottom ? h : h - band;
  if (vx1 <= vx0 || vy1 <= vy0) return;
  cv::Mat valid = m(cv::Rect(vx0, vy0, vx1 - vx0, vy1 - vy0));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(valid, labels, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> drop(n, 0);
  for (int i = 1; i < n; ++i) {
    const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
    const int cw = stats.at<int>(i, cv::CC_STAT_WIDTH), ch = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    const bool cut = (!edge.left && x == 0) || (!edge.top && y == 0) ||
                     (!edge.right && x + cw == valid.cols) ||
                     (!edge.bottom && y + ch == valid.rows);
    drop[i] = !cut && std::max(cw, ch) < o.min_component_px;
  }
  for (int y = 0; y < valid.rows; ++y) {
    uint8_t* r = valid.ptr<uint8_t>(y);
    const int* l = labels.ptr<int>(y);
    for (int x = 0; x < valid.cols; ++x) {
      if (drop[l[x]]) r[x] = 0;
    }
  }
}

}  // namespace soffit
