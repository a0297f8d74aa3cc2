// Finds an image's matching features on its pyramid: SIFT on the coarsest level and
// Shi-Tomasi corners on every level, both spread over a grid of cells.
//
// Why a grid: concrete is textured unevenly (a stain, a formwork joint, a bare patch), and a
// global "strongest N" puts every feature in the one busy corner of the frame, which makes the
// homography (and later the bundle adjustment) unstable. The paper splits the coarse level
// into blocks for the same reason. Each cell keeps its own strongest features, so weak
// texture still contributes where it is the best there is.
//
// SIFT runs on a copy of the coarsest level stretched to the full grey range (see
// MatchOptions::sift_stretch_percentile), because its contrast threshold is absolute.
// Corners closer to the border than half an NCC patch are dropped: no template fits there.
// Thread safety: Extract() is const and reentrant; corner detection of the levels' cells runs
// in parallel on TBB's pool.
#pragma once

#include "engine/match/image_features.h"
#include "engine/match/image_pyramid.h"
#include "engine/match/match_options.h"

namespace soffit {

class FeatureExtractor {
 public:
  // `options` must pass Check() (a failed check throws StatusError).
  explicit FeatureExtractor(const MatchOptions& options);

  // The pyramid must have options.levels levels.
  ImageFeatures Extract(const ImagePyramid& pyramid) const;

 private:
  void DetectSift(const GrayImage& coarse, ImageFeatures* features) const;
  std::vector<Eigen::Vector2f> DetectCorners(const GrayImage& image) const;

  MatchOptions options_;
};

}  // namespace soffit
