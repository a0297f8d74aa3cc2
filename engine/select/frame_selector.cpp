#include "engine/select/frame_selector.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>
#include <utility>

#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/check.h"
#include "engine/match/feature_extractor.h"
#include "engine/match/image_pyramid.h"
#include "engine/match/match_options.h"
#include "io/progress.h"

namespace soffit {
namespace {

std::string Bad(const char* field, const std::string& rule, double value) {
  std::ostringstream ss;
  ss << "FrameSelectorOptions." << field << ": " << rule << ", got " << value;
  return ss.str();
}

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

double Median(std::vector<double> v) {
  SOFFIT_CHECK(!v.empty(), "median of nothing");
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  const double upper = v[mid];
  if (v.size() % 2 == 1) return upper;
  return 0.5 * (upper + *std::max_element(v.begin(), v.begin() + mid));
}

double Variance(const cv::Mat& m) {
  cv::Scalar mean, stddev;
  cv::meanStdDev(m, mean, stddev);
  return stddev[0] * stddev[0];
}

// One rig instant of a strip: its images and the one that stands for it.
struct Instant {
  int strip = 0;
  int order = 0;
  std::vector<int> images;  // survey indices, ascending
  int analysis_image = 0;
};

// Strips in id order, each with its instants in capture order.
std::vector<std::vector<Instant>> InstantsByStrip(const Survey& survey, int camera) {
  std::map<std::pair<int, int>, std::vector<int>> grouped;
  for (int i = 0; i < static_cast<int>(survey.images.size()); ++i) {
    grouped[{survey.images[i].strip, survey.images[i].order}].push_back(i);
  }
  std::vector<std::vector<Instant>> strips;
  int current_strip = 0;
  for (auto& [key, images] : grouped) {
    if (strips.empty() || key.first != current_strip) {
      strips.emplace_back();
      current_strip = key.first;
    }
    Instant instant{key.first, key.second, std::move(images), -1};
    int lowest_camera = 0;
    for (int i : instant.images) {
      const int c = survey.images[i].camera;
      if (c == camera) {
        instant.analysis_image = i;
        break;
      }
      if (instant.analysis_image < 0 || c < lowest_camera) {
        instant.analysis_image = i;
        lowest_camera = c;
      }
    }
    strips.back().push_back(std::move(instant));
  }
  return strips;
}

cv::Mat DescriptorMatrix(const ImageFeatures& f) {
  cv::Mat m(static_cast<int>(f.descriptors.size()), kSiftDescriptorSize, CV_32F);
  for (int r = 0; r < m.rows; ++r) {
    float* row = m.ptr<float>(r);
    for (int c = 0; c < kSiftDescriptorSize; ++c) row[c] = f.descriptors[r][c];
  }
  return m;
}

// A keypoint of the analysis copy in full-resolution pixels (pixel centres at integers on
// both, as ImagePyramid maps its levels).
Eigen::Vector2d FullResolution(const FrameAnalysis& a, const SiftKeypoint& k) {
  return {a.scale_x * (k.x + 0.5) - 0.5, a.scale_y * (k.y + 0.5) - 0.5};
}

}  // namespace

Status FrameSelectorOptions::Check() const {
  if (!(overlap_low >= 0 && overlap_low <= 1)) {
    return Status::Invalid(Bad("overlap_low", "must be in [0, 1]", overlap_low));
  }
  if (!(overlap_high >= overlap_low && overlap_high <= 1)) {
    return Status::Invalid(Bad("overlap_high", "must be in [overlap_low, 1]", overlap_high));
  }
  if (camera < 0) return Status::Invalid(Bad("camera", "must be >= 0", camera));
  if (analysis_max_side_px < 64) {
    return Status::Invalid(
        Bad("analysis_max_side_px", "must be at least 64", analysis_max_side_px));
  }
  if (sift_max_features < 8) {
    return Status::Invalid(Bad("sift_max_features", "must be at least 8", sift_max_features));
  }
  if (!(ratio > 0 && ratio <= 1)) return Status::Invalid(Bad("ratio", "must be in (0, 1]", ratio));
  if (!(magnitude_tolerance > 0 && magnitude_tolerance < 1)) {
    return Status::Invalid(Bad("magnitude_tolerance", "must be in (0, 1)", magnitude_tolerance));
  }
  if (!(angle_tolerance_deg > 0 && angle_tolerance_deg < 45)) {
    return Status::Invalid(Bad("angle_tolerance_deg", "must be in (0, 45)", angle_tolerance_deg));
  }
  if (!(min_tolerance_px >= 0 && min_tolerance_px < 100)) {
    return Status::Invalid(Bad("min_tolerance_px", "must be in [0, 100)", min_tolerance_px));
  }
  if (min_inliers < 3)
    return Status::Invalid(Bad("min_inliers", "must be at least 3", min_inliers));
  if (!(min_sharpness_ratio >= 0 && min_sharpness_ratio < 1)) {
    return Status::Invalid(Bad("min_sharpness_ratio", "must be in [0, 1)", min_sharpness_ratio));
  }
  if (sharpness_window < 1) {
    return Status::Invalid(Bad("sharpness_window", "must be at least 1", sharpness_window));
  }
  if (max_images_in_flight < 1) {
    return Status::Invalid(Bad("max_images_in_flight", "must be at least 1", max_images_in_flight));
  }
  if (lookahead_batch < 1) {
    return Status::Invalid(Bad("lookahead_batch", "must be at least 1", lookahead_batch));
  }
  return Status::Ok();
}

FrameSelector::FrameSelector(const FrameSelectorOptions& options) : options_(options) {
  const Status s = options.Check();
  if (!s.ok()) throw StatusError(s);
}

FrameAnalysis FrameSelector::Analyse(const GrayImageView& image) const {
  SOFFIT_CHECK(!image.empty(), "empty image");
  const cv::Mat full(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.data),
                     static_cast<size_t>(image.stride));
  const double s = std::min(1.0, static_cast<double>(options_.analysis_max_side_px) /
                                     std::max(image.width, image.height));
  cv::Mat small = full;  // no copy when the image is already small enough
  if (s < 1) {
    cv::resize(full, small,
               cv::Size(std::max(1, static_cast<int>(std::lround(image.width * s))),
                        std::max(1, static_cast<int>(std::lround(image.height * s)))),
               0, 0, cv::INTER_AREA);
  }
  FrameAnalysis a;
  a.width = image.width;
  a.height = image.height;
  a.scale_x = static_cast<double>(image.width) / small.cols;
  a.scale_y = static_cast<double>(image.height) / small.rows;

  cv::Mat laplacian;
  cv::Laplacian(small, laplacian, CV_32F);
  a.sharpness = Variance(laplacian);

  // A one-level pyramid makes FeatureExtractor's SIFT (contrast stretch, grid spreading) run
  // on the analysis copy itself; its corners are not used, so it is asked for the fewest.
  MatchOptions match;
  match.levels = 1;
  match.ransac_threshold_px = {2.0};
  match.sift_max_features = options_.sift_max_features;
  match.max_corners = 4;
  const GrayImageView view{small.cols, small.rows, static_cast<int64_t>(small.step[0]), small.data};
  a.features = FeatureExtractor(match).Extract(ImagePyramid::Build(view, 1, 2.0));
  a.features.corners.clear();
  return a;
}

OverlapEstimate FrameSelector::EstimateOverlap(const FrameAnalysis& a,
                                               const FrameAnalysis& b) const {
  OverlapEstimate e;
  if (a.features.sift.size() < 2 || b.features.sift.size() < 2) return e;
  cv::BFMatcher matcher(cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(DescriptorMatrix(a.features), DescriptorMatrix(b.features), knn, 2);
  std::vector<Eigen::Vector2d> vectors;  // the paper's matching vectors u^k, full-res pixels
  for (const auto& m : knn) {
    if (m.size() < 2 || !(m[0].distance < options_.ratio * m[1].distance)) continue;
    vectors.push_back(FullResolution(b, b.features.sift[m[0].trainIdx]) -
                      FullResolution(a, a.features.sift[m[0].queryIdx]));
  }
  e.matches = static_cast<int>(vectors.size());
  if (e.matches < options_.min_inliers) return e;

  // The dominant vector (alpha_f, theta_f) from medians: robust to the false matches Eq. 1 is
  // there to remove. Angles are taken relative to the component-wise median's direction, so
  // their median does not straddle the +-180 degree seam.
  std::vector<double> xs, ys, magnitudes;
  for (const auto& u : vectors) {
    xs.push_back(u.x());
    ys.push_back(u.y());
    magnitudes.push_back(u.norm());
  }
  const double reference = std::atan2(Median(ys), Median(xs));
  std::vector<double> angles;
  for (const auto& u : vectors) {
    angles.push_back(std::remainder(std::atan2(u.y(), u.x()) - reference, 2 * kPi));
  }
  const double alpha_f = Median(magnitudes);
  const double theta_f = reference + Median(angles);
  const Eigen::Vector2d along(std::cos(theta_f), std::sin(theta_f));
  const Eigen::Vector2d across(-along.y(), along.x());
  const Eigen::Vector2d dominant = alpha_f * along;

  // Eq. 1, linearised: the magnitude test bounds the deviation along the dominant direction,
  // the angle test the deviation across it (alpha_f tan(theta_tr)). The floor keeps the box
  // from shrinking below the keypoints' own noise for short vectors.
  const double floor_px = options_.min_tolerance_px * 0.5 * (a.scale_x + a.scale_y);
  const double along_tol = std::max(options_.magnitude_tolerance * alpha_f, floor_px);
  const double across_tol =
      std::max(alpha_f * std::tan(DegToRad(options_.angle_tolerance_deg)), floor_px);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (const auto& u : vectors) {
    const Eigen::Vector2d d = u - dominant;
    if (std::abs(d.dot(along)) <= along_tol && std::abs(d.dot(across)) <= across_tol) {
      sum += u;
      ++e.inliers;
    }
  }
  if (e.inliers < options_.min_inliers) return e;
  e.ok = true;
  e.displacement_px = sum / e.inliers;
  // Eq. 2 with the frame of `a`: the part of it that the shifted copy still covers.
  const double w = a.width, h = a.height;
  e.ratio = std::max(0.0, w - std::abs(e.displacement_px.x())) *
            std::max(0.0, h - std::abs(e.displacement_px.y())) / (w * h);
  return e;
}

FrameSelection FrameSelector::Select(const Survey& survey) const {
  const std::vector<std::vector<Instant>> strips = InstantsByStrip(survey, options_.camera);
  FrameSelection result;
  for (const auto& strip : strips) result.instants += static_cast<int>(strip.size());
  std::vector<std::string> reason(survey.images.size());  // empty: kept

  Progress progress("select", result.instants, "frames");
  for (const auto& strip : strips) {
    const int n = static_cast<int>(strip.size());
    // Analysis, in parallel with at most max_images_in_flight images (decoded, downscaled
    // and in SIFT) at once; each result goes to its own slot.
    std::vector<std::optional<FrameAnalysis>> analysis(n);
    std::vector<std::string> drop(n);
    int next = 0;
    tbb::parallel_pipeline(
        static_cast<size_t>(options_.max_images_in_flight),
        tbb::make_filter<void, int>(tbb::filter_mode::serial_in_order,
                                    [&](tbb::flow_control& fc) {
                                      if (next == n) fc.stop();
                                      return next < n ? next++ : 0;
                                    }) &
            tbb::make_filter<int, void>(tbb::filter_mode::parallel, [&](int i) {
              const SurveyImage& image = survey.images[strip[i].analysis_image];
              Result<GrayImage> g = GrayImage::Read(image.file);
              if (g.ok()) {
                analysis[i] = Analyse(g->view());
              } else {
                drop[i] = "unreadable: " + g.status().message();
              }
              progress.Advance();
            }));

    // Blur, against the sharpness of the neighbours in the strip (blurred or not: the median
    // of a window outvotes an occasional blurred neighbour).
    for (int i = 0; i < n; ++i) {
      if (!analysis[i]) continue;
      std::vector<double> around;
      for (int j = std::max(0, i - options_.sharpness_window);
           j <= std::min(n - 1, i + options_.sharpness_window); ++j) {
        if (j != i && analysis[j]) around.push_back(analysis[j]->sharpness);
      }
      if (around.empty()) continue;
      const double median = Median(around);
      if (analysis[i]->sharpness < options_.min_sharpness_ratio * median) {
        drop[i] = "blurred: sharpness " + Fixed(analysis[i]->sharpness, 1) + " vs " +
                  Fixed(median, 1) + " around it";
      }
    }

    // The overlap walk over the instants that survived.
    std::vector<int> candidates;
    for (int i = 0; i < n; ++i) {
      if (drop[i].empty()) candidates.push_back(i);
    }
    const int m = static_cast<int>(candidates.size());
    int k = 0;  // position in `candidates` of the last kept instant
    while (k + 1 < m) {
      const Instant& from = strip[candidates[k]];
      const FrameAnalysis& from_analysis = *analysis[candidates[k]];
      int farthest = -1;
      std::vector<OverlapStep> looked;  // positions k+1 ... in order
      bool stop = false;
      for (int begin = k + 1; !stop && begin < m; begin += options_.lookahead_batch) {
        const int end = std::min(m, begin + options_.lookahead_batch);
        std::vector<OverlapEstimate> batch(end - begin);
        tbb::parallel_for(begin, end, [&](int p) {
          batch[p - begin] = EstimateOverlap(from_analysis, *analysis[candidates[p]]);
        });
        // Only the estimates up to the first one below the band count, so the result is the
        // same whatever the batch size.
        for (int p = begin; p < end; ++p) {
          const Instant& to = strip[candidates[p]];
          OverlapStep step;
          step.strip = from.strip;
          step.from_order = from.order;
          step.to_order = to.order;
          step.from_image = from.analysis_image;
          step.to_image = to.analysis_image;
          step.estimate = batch[p - begin];
          looked.push_back(step);
          if (step.estimate.ok && step.estimate.ratio >= options_.overlap_low) {
            farthest = p;
          } else {
            stop = true;
            break;
          }
        }
      }
      const int next = farthest >= 0 ? farthest : k + 1;
      OverlapStep& chosen = looked[next - k - 1];
      chosen.kept = true;
      chosen.below_band = farthest < 0;
      chosen.above_band = farthest >= 0 && chosen.estimate.ratio > options_.overlap_high;
      for (int p = k + 1; p < next; ++p) {
        drop[candidates[p]] = "redundant: overlap " + Fixed(looked[p - k - 1].estimate.ratio, 2) +
                              " with kept s" + std::to_string(from.strip) + " order " +
                              std::to_string(from.order);
      }
      result.steps.insert(result.steps.end(), looked.begin(), looked.end());
      k = next;
    }

    for (int i = 0; i < n; ++i) {
      if (drop[i].empty()) ++result.kept_instants;
      for (int image : strip[i].images) reason[image] = drop[i];
    }
  }
  progress.Finish();

  for (int i = 0; i < static_cast<int>(survey.images.size()); ++i) {
    if (reason[i].empty()) {
      result.kept_images.push_back(i);
    } else {
      result.dropped.push_back({i, reason[i]});
    }
  }
  return result;
}

Survey SelectedSurvey(const Survey& survey, const FrameSelection& selection) {
  Survey out = survey;
  out.images.clear();
  out.images.reserve(selection.kept_images.size());
  for (int i : selection.kept_images) {
    SOFFIT_CHECK(i >= 0 && i < static_cast<int>(survey.images.size()),
                 "selection names image " << i << " of a survey of " << survey.images.size());
    out.images.push_back(survey.images[i]);
  }
  return out;
}

}  // namespace soffit
