#include "engine/crack/crack_metrics.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace soffit {
namespace {

double Ratio(int64_t a, int64_t b) { return b > 0 ? static_cast<double>(a) / b : 0.0; }

// Pixels of `a` (non-zero) within `tolerance` of a non-zero pixel of `b`.
int64_t CountNear(const cv::Mat& a, const cv::Mat& b, double tolerance) {
  if (tolerance <= 0) return cv::countNonZero(a & b);
  // Distance from every pixel to the nearest non-zero pixel of b.
  cv::Mat inverted = (b == 0);
  cv::Mat dist;
  cv::distanceTransform(inverted, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  int64_t n = 0;
  for (int y = 0; y < a.rows; ++y) {
    const uint8_t* ar = a.ptr<uint8_t>(y);
    const float* dr = dist.ptr<float>(y);
    for (int x = 0; x < a.cols; ++x) n += (ar[x] != 0 && dr[x] <= tolerance + 1e-4) ? 1 : 0;
  }
  return n;
}

}  // namespace

void BlockConfusion::Add(bool truth, bool predicted) {
  if (truth) {
    (predicted ? tp : fn) += 1;
  } else {
    (predicted ? fp : tn) += 1;
  }
}

BlockConfusion& BlockConfusion::operator+=(const BlockConfusion& o) {
  tp += o.tp;
  fp += o.fp;
  tn += o.tn;
  fn += o.fn;
  return *this;
}

double BlockConfusion::accuracy() const { return Ratio(tp + tn, total()); }
double BlockConfusion::sensitivity() const { return Ratio(tp, tp + fn); }
double BlockConfusion::precision() const { return Ratio(tp, tp + fp); }
double BlockConfusion::specificity() const { return Ratio(tn, tn + fp); }

nlohmann::json BlockConfusion::ToJson() const {
  return {{"tp", tp},
          {"fp", fp},
          {"tn", tn},
          {"fn", fn},
          {"accuracy", accuracy()},
          {"sensitivity", sensitivity()},
          {"precision", precision()},
          {"specificity", specificity()},
          {"balanced_accuracy", balanced_accuracy()}};
}

PixelScore& PixelScore::operator+=(const PixelScore& o) {
  detected += o.detected;
  truth += o.truth;
  detected_correct += o.detected_correct;
  truth_found += o.truth_found;
  return *this;
}

double PixelScore::precision() const { return Ratio(detected_correct, detected); }
double PixelScore::recall() const { return Ratio(truth_found, truth); }
double PixelScore::f1() const {
  const double p = precision(), r = recall();
  return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
}

nlohmann::json PixelScore::ToJson() const {
  return {{"precision", precision()},
          {"recall", recall()},
          {"f1", f1()},
          {"detected_pixels", detected},
          {"truth_pixels", truth},
          {"detected_correct", detected_correct},
          {"truth_found", truth_found}};
}

PixelScore ScorePixels(const uint8_t* detected, const uint8_t* truth, int width, int height,
                       double tolerance, int64_t stride) {
  const size_t step = stride > 0 ? static_cast<size_t>(stride) : static_cast<size_t>(width);
  const cv::Mat d = cv::Mat(height, width, CV_8U, const_cast<uint8_t*>(detected), step) != 0;
  const cv::Mat raw(height, width, CV_8U, const_cast<uint8_t*>(truth), step);
  const cv::Mat t = raw == 255;  // crack
  const cv::Mat any = raw != 0;  // crack or uncertain
  const cv::Mat uncertain = any & ~t;
  PixelScore s;
  // Detections on uncertain pixels count neither way.
  const cv::Mat scored = d & ~uncertain;
  s.detected = cv::countNonZero(scored);
  s.truth = cv::countNonZero(t);
  s.detected_correct = s.detected > 0 && s.truth > 0 ? CountNear(scored, any, tolerance) : 0;
  s.truth_found = s.detected > 0 && s.truth > 0 ? CountNear(t, d, tolerance) : 0;
  return s;
}

}  // namespace soffit
