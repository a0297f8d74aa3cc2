#include "engine/match/feature_extractor.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <tbb/parallel_for.h>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/check.h"

namespace soffit {
namespace {

cv::Mat AsMat(const GrayImage& image) {
  return cv::Mat(image.height(), image.width(), CV_8UC1, const_cast<uint8_t*>(image.data()));
}

struct CellGrid {
  int cols = 1;
  int rows = 1;
  int count() const { return cols * rows; }
};

// `along_longer` cells along the longer side; square-ish cells on the shorter one.
CellGrid GridFor(int width, int height, int along_longer) {
  CellGrid g;
  const int longer = std::max(width, height);
  const int shorter = std::min(width, height);
  const int across = std::max(
      1, static_cast<int>(std::lround(along_longer * double(shorter) / std::max(1, longer))));
  if (width >= height) {
    g.cols = along_longer;
    g.rows = across;
  } else {
    g.cols = across;
    g.rows = along_longer;
  }
  return g;
}

// SIFT's contrast threshold is absolute (a fraction of the grey range), while concrete frames
// often use a fifth of that range or less. Stretching the level so its `percentile` and
// 100 - `percentile` grey values span 0..255 makes the threshold mean the same on dull and
// bright frames. Returns the input unchanged when it is flat or already spans the range.
cv::Mat StretchContrast(const cv::Mat& image, double percentile) {
  if (percentile <= 0) return image;
  int histogram[256] = {0};
  for (int y = 0; y < image.rows; ++y) {
    const uint8_t* row = image.ptr<uint8_t>(y);
    for (int x = 0; x < image.cols; ++x) ++histogram[row[x]];
  }
  const double total = static_cast<double>(image.total());
  int lo = 0, hi = 255;
  for (double seen = 0; lo < 255 && (seen += histogram[lo]) < total * percentile / 100; ++lo) {
  }
  for (double seen = 0; hi > 0 && (seen += histogram[hi]) < total * percentile / 100; --hi) {
  }
  if (hi - lo < 4 || (lo == 0 && hi == 255)) return image;
  cv::Mat stretched;
  image.convertTo(stretched, CV_8U, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
  return stretched;
}

}  // namespace

int64_t ImageFeatures::bytes() const {
  int64_t total = static_cast<int64_t>(sift.size() * sizeof(SiftKeypoint) +
                                       descriptors.size() * sizeof(SiftDescriptor));
  for (const auto& c : corners) total += static_cast<int64_t>(c.size() * sizeof(c[0]));
  return total;
}

FeatureExtractor::FeatureExtractor(const MatchOptions& options) : options_(options) {
  const Status s = options.Check();
  if (!s.ok()) throw StatusError(s);
}

ImageFeatures FeatureExtractor::Extract(const ImagePyramid& pyramid) const {
  SOFFIT_CHECK(pyramid.levels() == options_.levels, "pyramid has " << pyramid.levels()
                                                                   << " levels, options ask for "
                                                                   << options_.levels);
  ImageFeatures f;
  f.width = pyramid.width();
  f.height = pyramid.height();
  f.levels = pyramid.levels();
  f.downscale = options_.downscale;
  f.options_fingerprint = options_.FeatureFingerprint();
  DetectSift(pyramid.level(pyramid.levels() - 1), &f);
  f.corners.resize(pyramid.levels());
  for (int l = 0; l < pyramid.levels(); ++l) f.corners[l] = DetectCorners(pyramid.level(l));
  return f;
}

void FeatureExtractor::DetectSift(const GrayImage& coarse, ImageFeatures* features) const {
  const cv::Mat image = StretchContrast(AsMat(coarse), options_.sift_stretch_percentile);
  // CV_8U descriptors: OpenCV's SIFT descriptor values are integers in [0, 255] either way,
  // so storing bytes loses nothing and quarters the feature files.
  cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(0, 3, options_.sift_contrast_threshold, 10.0, 1.6, CV_8U);
  std::vector<cv::KeyPoint> all;
  sift->detect(image, all);

  // Rank each keypoint within its grid cell, then keep by rank across cells: every cell's
  // best first, then every cell's second best, ... until the budget is spent.
  const int g = options_.sift_grid;
  std::vector<std::vector<int>> cells(static_cast<size_t>(g) * g);
  for (int i = 0; i < static_cast<int>(all.size()); ++i) {
    const int cx = std::clamp(static_cast<int>(all[i].pt.x * g / coarse.width()), 0, g - 1);
    const int cy = std::clamp(static_cast<int>(all[i].pt.y * g / coarse.height()), 0, g - 1);
    cells[static_cast<size_t>(cy) * g + cx].push_back(i);
  }
  std::vector<std::pair<int, int>> rank_index;  // (rank in cell, keypoint index)
  for (auto& cell : cells) {
    std::stable_sort(cell.begin(), cell.end(),
                     [&](int a, int b) { return all[a].response > all[b].response; });
    for (int r = 0; r < static_cast<int>(cell.size()); ++r) rank_index.push_back({r, cell[r]});
  }
  std::stable_sort(rank_index.begin(), rank_index.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  if (static_cast<int>(rank_index.size()) > options_.sift_max_features) {
    rank_index.resize(options_.sift_max_features);
  }
  std::vector<cv::KeyPoint> kept;
  kept.reserve(rank_index.size());
  for (const auto& ri : rank_index) kept.push_back(all[ri.second]);

  cv::Mat descriptors;
  if (!kept.empty()) sift->compute(image, kept, descriptors);
  SOFFIT_CHECK(
      kept.empty() || (descriptors.rows == static_cast<int>(kept.size()) &&
                       descriptors.cols == kSiftDescriptorSize && descriptors.type() == CV_8U),
      "unexpected SIFT descriptor matrix " << descriptors.rows << "x" << descriptors.cols);
  features->sift.resize(kept.size());
  features->descriptors.resize(kept.size());
  for (size_t i = 0; i < kept.size(); ++i) {
    const cv::KeyPoint& k = kept[i];
    features->sift[i] = {k.pt.x, k.pt.y, k.size, k.angle, k.response, k.octave};
    std::memcpy(features->descriptors[i].data(), descriptors.ptr<uint8_t>(static_cast<int>(i)),
                kSiftDescriptorSize);
  }
}

std::vector<Eigen::Vector2f> FeatureExtractor::DetectCorners(const GrayImage& level) const {
  // A corner needs its whole NCC patch inside the image (plus one pixel for interpolation).
  const int margin = options_.ncc_patch_size / 2 + 1;
  const int x0 = margin, y0 = margin;
  const int x1 = level.width() - margin, y1 = level.height() - margin;  // exclusive
  if (x1 - x0 < 3 || y1 - y0 < 3) return {};
  const CellGrid grid = GridFor(x1 - x0, y1 - y0, options_.corner_grid);
  // Floor, so the total stays within max_corners (unless there are more cells than that).
  const int per_cell = std::max(1, options_.max_corners / grid.count());
  const cv::Mat image = AsMat(level);

  std::vector<std::vector<cv::Point2f>> found(grid.count());
  tbb::parallel_for(0, grid.count(), [&](int c) {
    const int cx = c % grid.cols, cy = c / grid.cols;
    const int ax = x0 + (x1 - x0) * cx / grid.cols, bx = x0 + (x1 - x0) * (cx + 1) / grid.cols;
    const int ay = y0 + (y1 - y0) * cy / grid.rows, by = y0 + (y1 - y0) * (cy + 1) / grid.rows;
    if (bx - ax < 3 || by - ay < 3) return;
    const cv::Mat roi = image(cv::Rect(ax, ay, bx - ax, by - ay));
    std::vector<cv::Point2f> pts;
    cv::goodFeaturesToTrack(roi, pts, per_cell, options_.corner_quality,
                            options_.corner_min_distance, cv::noArray(), 3, false);
    for (auto& p : pts) p += cv::Point2f(static_cast<float>(ax), static_cast<float>(ay));
    found[c] = std::move(pts);
  });

  std::vector<Eigen::Vector2f> corners;
  for (const auto& cell : found) {
    for (const auto& p : cell) corners.emplace_back(p.x, p.y);
  }
  return corners;
}

}  // namespace soffit
