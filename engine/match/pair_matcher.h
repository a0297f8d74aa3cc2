// PairMatcher: matches two overlapping photos coarse to fine on a three-level pyramid, as the
// bridge-bottom stitching paper does (Section 3.1.2, Fig. 8).
//
//   coarsest level  SIFT keypoints, Lowe's ratio test, RANSAC  -> first homography
//   middle level    Shi-Tomasi corners searched by NCC >= 0.8 in windows the homography
//                   predicts, RANSAC                          -> better homography
//   full resolution the same again                            -> final homography, inliers
//
// Concrete is often too bland for SIFT at a sixteenth of the pixels; the guided stages are
// what make such pairs work. When SIFT finds fewer than `min_sift_inliers` (or an implausible
// homography), a caller-supplied prediction (from the rough poses) seeds the guided stages
// instead, starting one level coarser with a wide window. Each guided level's window radius
// follows the current homography's uncertainty; a level that fails to improve the homography
// passes it on unchanged (with its uncertainty), and only the full-resolution level must
// succeed. Both images' corners are searched, each in the other image.
//
// Failure is a value: PairMatch::ok is false with a one-line reason (no overlap, too little
// texture), never an exception. Exceptions (StatusError) mean misuse: features or pyramids
// that do not belong to these options.
//
// Thread safety: Match() is const and reentrant; many pairs may be matched at once (the
// corner searches inside run on TBB's pool). Memory: per call, the corners' match lists and
// small per-task templates; the pyramids and features are the caller's.
#pragma once

#include <optional>

#include <Eigen/Core>

#include "engine/match/gray_image.h"
#include "engine/match/image_features.h"
#include "engine/match/image_pyramid.h"
#include "engine/match/match_options.h"
#include "engine/match/pair_match.h"

namespace soffit {

class PairMatcher {
 public:
  // `options` must pass Check(); a failed check throws StatusError.
  explicit PairMatcher(const MatchOptions& options);
  const MatchOptions& options() const { return options_; }

  // Matches B against A. The pyramids must have options().levels levels and the features
  // must come from FeatureExtractor with these options on the same images.
  // `predicted_a_from_b` (full-resolution pixels, B -> A) is used only when SIFT fails.
  PairMatch Match(const ImagePyramid& a, const ImageFeatures& features_a, const ImagePyramid& b,
                  const ImageFeatures& features_b,
                  const std::optional<Eigen::Matrix3d>& predicted_a_from_b = std::nullopt) const;

  // Convenience for one pair: builds both pyramids and extracts both images' features.
  PairMatch Match(const GrayImageView& a, const GrayImageView& b,
                  const std::optional<Eigen::Matrix3d>& predicted_a_from_b = std::nullopt) const;

 private:
  MatchOptions options_;
};

}  // namespace soffit
