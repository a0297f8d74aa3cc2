// Every knob of pairwise matching (engine/match), with the defaults the bridge-bottom
// stitching paper uses where it gives one.
//
// Levels are numbered from the full-resolution image: level 0 is the image itself, level
// `levels - 1` the coarsest. Per-level vectors are indexed by that number and must have
// exactly `levels` entries; thresholds and radii are in pixels *of that level*.
// Thread safety: a plain value.
#pragma once

#include <cstdint>
#include <vector>

#include "io/status.h"

namespace soffit {

struct MatchOptions {
  // Pyramid. The paper's three levels at 1/4 and 1/16 of the pixels: a linear factor of 2.
  int levels = 3;
  double downscale = 2.0;  // linear size ratio between consecutive levels

  // Coarsest level: SIFT, Lowe's ratio test, RANSAC.
  int sift_max_features = 1500;           // kept per image, spread over a grid (the paper's blocks)
  int sift_grid = 4;                      // cells per side of that grid
  double sift_contrast_threshold = 0.02;  // after the stretch below; OpenCV: 0.04
  // The coarsest level is stretched so that this percentile and its mirror span 0..255
  // before SIFT, so the (absolute) contrast threshold suits dull frames too. 0 = off.
  double sift_stretch_percentile = 1.0;
  double ratio = 0.8;         // nearest / second nearest descriptor distance
  int min_sift_inliers = 15;  // fewer and the SIFT homography is not trusted

  // Guided levels: Shi-Tomasi corners, searched by NCC (Eq. 1) around the predicted position.
  int max_corners = 1000;           // per image and level, spread over a grid
  int corner_grid = 8;              // cells along the longer side of that grid
  double corner_quality = 0.01;     // goodFeaturesToTrack's qualityLevel, relative to the cell
  int corner_min_distance = 6;      // level pixels between corners
  int ncc_patch_size = 15;          // m = n of Eq. 1 (odd)
  double min_ncc = 0.8;             // tau of the paper
  double min_patch_contrast = 2.0;  // grey-level standard deviation below which NCC is noise
  // A peak must beat every other local maximum in its window by this much: the wider the
  // window, the likelier some unrelated patch correlates above min_ncc by chance.
  double min_ncc_margin = 0.02;
  // The search window's radius follows the uncertainty of the current homography: after a
  // level is solved, 2 x its RANSAC threshold (scaled to full resolution); for a predicted
  // homography, `predicted_uncertainty_px`. The radius in level pixels is clamped to these.
  int min_search_radius = 3;
  int max_search_radius = 40;
  double predicted_uncertainty_px = 64.0;  // full-resolution pixels, for a caller's prediction

  // RANSAC reprojection threshold per level, in that level's pixels (index 0 = full res).
  std::vector<double> ransac_threshold_px = {1.5, 1.5, 2.0};
  int ransac_max_iterations = 2000;
  double ransac_confidence = 0.995;
  int min_inliers = 20;  // per guided level; the full-resolution level must reach it

  // Field-naming message for the first bad value; Ok when every value is usable.
  Status Check() const;

  // Identifies the options that shape an image's stored features (pyramid, SIFT, corners),
  // so a feature file written under other options is recomputed rather than reused.
  uint64_t FeatureFingerprint() const;
  // Identifies every option (a stored pair match is reused only under the same options).
  uint64_t MatchFingerprint() const;
};

}  // namespace soffit
