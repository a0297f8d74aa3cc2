#include "engine/match/match_options.h"

#include <cmath>
#include <cstring>
#include <sstream>
#include <string>

namespace soffit {
namespace {

std::string Bad(const char* field, const std::string& rule, double value) {
  std::ostringstream ss;
  ss << "MatchOptions." << field << ": " << rule << ", got " << value;
  return ss.str();
}

// FNV-1a over the bytes of each value: stable across runs and builds on one architecture,
// which is all a cache key needs.
class Fingerprint {
 public:
  template <typename T>
  void Add(T value) {
    unsigned char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    for (unsigned char b : bytes) hash_ = (hash_ ^ b) * 1099511628211ull;
  }
  uint64_t value() const { return hash_; }

 private:
  uint64_t hash_ = 14695981039346656037ull;
};

}  // namespace

Status MatchOptions::Check() const {
  if (levels < 1 || levels > 8) return Status::Invalid(Bad("levels", "must be in [1, 8]", levels));
  if (!(downscale >= 1.5 && downscale <= 8)) {
    return Status::Invalid(Bad("downscale", "must be in [1.5, 8]", downscale));
  }
  if (sift_max_features < 8) {
    return Status::Invalid(Bad("sift_max_features", "must be at least 8", sift_max_features));
  }
  if (sift_grid < 1 || sift_grid > 32) {
    return Status::Invalid(Bad("sift_grid", "must be in [1, 32]", sift_grid));
  }
  if (!(sift_contrast_threshold > 0 && sift_contrast_threshold < 1)) {
    return Status::Invalid(
        Bad("sift_contrast_threshold", "must be in (0, 1)", sift_contrast_threshold));
  }
  if (!(sift_stretch_percentile >= 0 && sift_stretch_percentile < 50)) {
    return Status::Invalid(
        Bad("sift_stretch_percentile", "must be in [0, 50)", sift_stretch_percentile));
  }
  if (!(ratio > 0 && ratio <= 1)) return Status::Invalid(Bad("ratio", "must be in (0, 1]", ratio));
  if (min_sift_inliers < 4) {
    return Status::Invalid(Bad("min_sift_inliers", "must be at least 4", min_sift_inliers));
  }
  if (max_corners < 4)
    return Status::Invalid(Bad("max_corners", "must be at least 4", max_corners));
  if (corner_grid < 1 || corner_grid > 64) {
    return Status::Invalid(Bad("corner_grid", "must be in [1, 64]", corner_grid));
  }
  if (!(corner_quality > 0 && corner_quality < 1)) {
    return Status::Invalid(Bad("corner_quality", "must be in (0, 1)", corner_quality));
  }
  if (corner_min_distance < 1) {
    return Status::Invalid(Bad("corner_min_distance", "must be at least 1", corner_min_distance));
  }
  if (ncc_patch_size < 5 || ncc_patch_size > 63 || ncc_patch_size % 2 == 0) {
    return Status::Invalid(Bad("ncc_patch_size", "must be odd and in [5, 63]", ncc_patch_size));
  }
  if (!(min_ncc > 0 && min_ncc < 1)) {
    return Status::Invalid(Bad("min_ncc", "must be in (0, 1)", min_ncc));
  }
  if (!(min_patch_contrast >= 0 && std::isfinite(min_patch_contrast))) {
    return Status::Invalid(
        Bad("min_patch_contrast", "must be finite and >= 0", min_patch_contrast));
  }
  if (!(min_ncc_margin >= 0 && min_ncc_margin < 1)) {
    return Status::Invalid(Bad("min_ncc_margin", "must be in [0, 1)", min_ncc_margin));
  }
  if (min_search_radius < 1) {
    return Status::Invalid(Bad("min_search_radius", "must be at least 1", min_search_radius));
  }
  if (max_search_radius < min_search_radius || max_search_radius > 256) {
    return Status::Invalid(
        Bad("max_search_radius", "must be in [min_search_radius, 256]", max_search_radius));
  }
  if (!(predicted_uncertainty_px > 0 && std::isfinite(predicted_uncertainty_px))) {
    return Status::Invalid(
        Bad("predicted_uncertainty_px", "must be finite and > 0", predicted_uncertainty_px));
  }
  if (static_cast<int>(ransac_threshold_px.size()) != levels) {
    return Status::Invalid(Bad("ransac_threshold_px",
                               "needs one entry per level (" + std::to_string(levels) + ") but has",
                               static_cast<double>(ransac_threshold_px.size())));
  }
  for (size_t i = 0; i < ransac_threshold_px.size(); ++i) {
    const double t = ransac_threshold_px[i];
    if (!(t > 0 && t < 100)) {
      return Status::Invalid(Bad(("ransac_threshold_px[" + std::to_string(i) + "]").c_str(),
                                 "must be in (0, 100)", t));
    }
  }
  if (ransac_max_iterations < 10) {
    return Status::Invalid(
        Bad("ransac_max_iterations", "must be at least 10", ransac_max_iterations));
  }
  if (!(ransac_confidence > 0 && ransac_confidence < 1)) {
    return Status::Invalid(Bad("ransac_confidence", "must be in (0, 1)", ransac_confidence));
  }
  if (min_inliers < 4)
    return Status::Invalid(Bad("min_inliers", "must be at least 4", min_inliers));
  return Status::Ok();
}

uint64_t MatchOptions::FeatureFingerprint() const {
  Fingerprint f;
  f.Add(1);  // bump when the extraction code changes what it stores for the same options
  f.Add(levels);
  f.Add(downscale);
  f.Add(sift_max_features);
  f.Add(sift_grid);
  f.Add(sift_contrast_threshold);
  f.Add(sift_stretch_percentile);
  f.Add(max_corners);
  f.Add(corner_grid);
  f.Add(corner_quality);
  f.Add(corner_min_distance);
  f.Add(ncc_patch_size);  // sets the border margin inside which no corner is kept
  return f.value();
}

uint64_t MatchOptions::MatchFingerprint() const {
  Fingerprint f;
  f.Add(1);  // bump when the matching code changes what it stores for the same options
  f.Add(FeatureFingerprint());
  f.Add(ratio);
  f.Add(min_sift_inliers);
  f.Add(min_ncc);
  f.Add(min_patch_contrast);
  f.Add(min_ncc_margin);
  f.Add(min_search_radius);
  f.Add(max_search_radius);
  f.Add(predicted_uncertainty_px);
  for (double t : ransac_threshold_px) f.Add(t);
  f.Add(ransac_max_iterations);
  f.Add(ransac_confidence);
  f.Add(min_inliers);
  return f.value();
}

}  // namespace soffit
