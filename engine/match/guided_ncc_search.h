// The guided stage of pyramid matching (internal to engine/match): each corner of one image is
// looked for in the other inside a small window around where the current homography puts it,
// and accepted when the normalised cross-correlation (the paper's Eq. 1) peaks above a
// threshold.
//
// The template is not the raw patch around the corner but that patch resampled through the
// homography into the other image's frame (bilinear), so a rotation, scale change or
// perspective between the images does not lower the correlation; the peak is refined to
// sub-pixel by a parabola through its neighbours on each axis. Peaks on the window's border
// are rejected: the true maximum may lie outside; so are peaks that another local maximum in
// the window nearly equals (repetitive or featureless texture), when a margin is asked for.
// Thread safety: Search() is reentrant; it runs the corners in parallel on TBB's pool (each
// task owns its scratch), and returns matches in corner order whatever the thread count.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "engine/match/gray_image.h"

namespace soffit {

struct GuidedMatch {
  Eigen::Vector2d point_in_src;  // the corner
  Eigen::Vector2d point_in_dst;  // the correlation peak
  float ncc = 0;
};

struct GuidedSearchParams {
  int patch_size = 15;  // odd
  int radius = 4;       // window half-size around the prediction, dst pixels
  double min_ncc = 0.8;
  double min_patch_contrast = 2.0;  // template grey-level standard deviation
  double min_margin = 0.0;          // best peak minus the best other local peak in the window
};

struct GuidedSearchResult {
  std::vector<GuidedMatch> matches;
  int candidates = 0;  // corners whose predicted position lies in dst (the overlap)
};

GuidedSearchResult GuidedNccSearch(const GrayImage& src, const GrayImage& dst,
                                   const Eigen::Matrix3d& dst_from_src,
                                   const std::vector<Eigen::Vector2f>& corners_in_src,
                                   const GuidedSearchParams& params);

}  // namespace soffit
