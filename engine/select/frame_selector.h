// Frame selection: which rig instants of a survey to stitch, by overlap ratio and sharpness,
// as in Section 2.1 of the loop-closure paper (Eqs. 1-2), applied per strip.
//
// A survey captured from a moving truck is denser than stitching needs (where the truck
// slowed or paused, consecutive frames nearly repeat) and holds blurred frames; both add
// stitching error and cost. Selection works on whole rig instants (all images with the same
// strip and order), so the rig stays complete for the bundle adjustment:
//
//   1. Analyse: each instant's analysis camera image is read (GrayImage::Read), downscaled
//      (INTER_AREA, longer side <= analysis_max_side_px), and gets a sharpness (variance of
//      the Laplacian) and coarse SIFT features (engine/match's FeatureExtractor on a
//      one-level pyramid).
//   2. Blur: an instant whose sharpness is below min_sharpness_ratio x the median of the
//      instants around it (sharpness_window on each side, same strip) is dropped. Relative,
//      not absolute, because texture and exposure change the Laplacian's variance far more
//      than blur does between surveys, but little between neighbouring frames.
//   3. Overlap walk: from the last kept instant k, instants j = k+1, k+2, ... are compared
//      with k until the first one below overlap_low (overlap falls with distance along a
//      strip, so none beyond would do); the walk keeps the farthest j whose overlap ratio
//      R(k, j) is still >= overlap_low and drops those it passed over as redundant. If
//      already k+1 is below overlap_low it is kept all the same: skipping it would leave a
//      gap wider still. An overlap that cannot be estimated (too few inliers) counts as below
//      the band, so doubt keeps frames rather than dropping them. The first sharp instant of
//      each strip is always kept.
//   Overlap ratio (Eqs. 1-2): SIFT matches by Lowe's ratio test give displacement vectors;
//   those whose magnitude or direction is off the dominant one (the medians) by more than
//   the tolerances are rejected; the inliers' mean (X, Y) gives
//   R = (W - |X|)(H - |Y|) / (W H). It assumes the frames differ by a translation in the
//   image, as for a rig driven along a strip at a steady distance.
//
// overlap_high does not steer the walk (the farthest instant >= overlap_low is in the band
// whenever the capture is dense enough to have one there); a kept step above it means the
// capture was too sparse to hit the band, and is flagged in OverlapStep::above_band.
//
// Thread safety: FrameSelector is immutable; Select() and the other members are const and
// reentrant, and run their per-image work on TBB's pool. Memory: at most
// max_images_in_flight images are being analysed at once, each a decoded full-resolution
// frame, its downscaled copy and SIFT's scratch (see that option); the features of one strip
// (about 150 bytes per keypoint, up to sift_max_features per instant) are kept while that
// strip is walked and dropped after. No pixels outlive an image's analysis.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/match/gray_image.h"
#include "engine/match/image_features.h"
#include "io/status.h"
#include "io/survey.h"

namespace soffit {

struct FrameSelectorOptions {
  // The overlap band, as a fraction of a frame's area (the paper's R_tr,l and R_tr,h).
  double overlap_low = 0.55;
  double overlap_high = 0.65;
  // The camera whose image stands for its instant; an instant without it uses its
  // lowest-numbered camera.
  int camera = 0;

  // Analysis copy: longer side at most this many pixels (never upscaled). Overlap needs only
  // coarse features, and motion blur (0.3% of the frame width and more) is still 2+ pixels
  // at this size, with less sensor noise to hide it than at full resolution. On 3000x2000
  // frames 640 and 1024 made the same choices, 640 in half the time and memory.
  int analysis_max_side_px = 640;
  // Images being read and analysed at once (the pipeline's token count): the memory bound.
  // Each costs its decoded frame plus OpenCV SIFT's scratch, about 230 bytes per analysis
  // pixel (it works on a 2x upsampled float pyramid): some 60 MB at 640x427.
  int max_images_in_flight = 4;
  int sift_max_features = 1000;  // per image, spread over a grid (FeatureExtractor)
  double ratio = 0.8;            // Lowe's ratio test
  // Eq. 1's inlier band around the dominant vector: magnitude within this fraction of the
  // dominant magnitude (the paper's +-5%), direction within angle_tolerance_deg. Both are
  // widened to at least min_tolerance_px (analysis pixels), or a near-duplicate's vectors of
  // a pixel or two would be judged by an angle that noise alone decides.
  double magnitude_tolerance = 0.05;
  double angle_tolerance_deg = 3.0;
  double min_tolerance_px = 1.5;
  int min_inliers = 12;  // fewer and the overlap is unknown (treated as below the band)

  // Blur: dropped when sharpness < min_sharpness_ratio x the median of up to
  // sharpness_window instants on each side. A narrow window, because texture changes along
  // a strip (rich aggregate, then bland paste) move the Laplacian's variance as much as blur
  // does: on tiny synthetic surveys (seeds 1-5, 3-5 px of blur) +-2 instants kept every
  // sharp frame above 0.59 of its neighbours and every blurred one below 0.46; +-3 let a
  // sharp frame at a texture edge fall to 0.48.
  double min_sharpness_ratio = 0.5;
  int sharpness_window = 2;

  // The walk compares this many instants ahead at once (in parallel); a pure speed knob, it
  // never changes the result.
  int lookahead_batch = 4;

  // Field-naming message for the first bad value; Ok when every value is usable.
  Status Check() const;
};

// One image's analysis: what the walk keeps of it.
struct FrameAnalysis {
  int width = 0;  // full-resolution size
  int height = 0;
  double scale_x = 1;  // full-resolution pixels per analysis pixel
  double scale_y = 1;
  double sharpness = 0;  // variance of the Laplacian of the analysis copy
  ImageFeatures features;
};

struct OverlapEstimate {
  bool ok = false;                                            // enough inliers to trust `ratio`
  double ratio = 0;                                           // Eq. 2, in [0, 1]; 0 when !ok
  Eigen::Vector2d displacement_px = Eigen::Vector2d::Zero();  // b minus a, full-res pixels
  int matches = 0;                                            // after the ratio test
  int inliers = 0;                                            // after Eq. 1
};

// An image left out, with a one-line reason, e.g. "blurred: sharpness 12.1 vs 48.3 around
// it" or "redundant: overlap 0.97 with kept s0 order 4".
struct DroppedFrame {
  int image = 0;  // index into Survey::images
  std::string reason;
};

// One overlap the walk estimated, between the last kept instant and a later one.
struct OverlapStep {
  int strip = 0;
  int from_order = 0;  // the last kept instant
  int to_order = 0;
  int from_image = 0;  // the analysis images compared (indices into Survey::images)
  int to_image = 0;
  OverlapEstimate estimate;
  bool kept = false;        // the walk kept `to_order` after `from_order`
  bool below_band = false;  // kept although below overlap_low (no closer instant was left)
  bool above_band = false;  // kept although above overlap_high (the next was below the band)
};

struct FrameSelection {
  std::vector<int> kept_images;       // indices into Survey::images, ascending
  std::vector<DroppedFrame> dropped;  // in survey order
  std::vector<OverlapStep> steps;     // every estimate the walk made, strip by strip
  int instants = 0;
  int kept_instants = 0;
};

class FrameSelector {
 public:
  // `options` must pass Check() (a failed check throws StatusError).
  explicit FrameSelector(const FrameSelectorOptions& options);
  const FrameSelectorOptions& options() const { return options_; }

  // Selects the instants of `survey` to keep. Images are read from SurveyImage::file; an
  // unreadable analysis image drops its instant ("unreadable: ..."). Reports progress.
  FrameSelection Select(const Survey& survey) const;

  // The two halves of the walk's measurements, for callers and tests that need them alone.
  FrameAnalysis Analyse(const GrayImageView& image) const;
  OverlapEstimate EstimateOverlap(const FrameAnalysis& a, const FrameAnalysis& b) const;

 private:
  FrameSelectorOptions options_;
};

// `survey` with only the kept images, in their original order (image i of the result is
// survey image selection.kept_images[i]); everything else is copied unchanged.
Survey SelectedSurvey(const Survey& survey, const FrameSelection& selection);

}  // namespace soffit
