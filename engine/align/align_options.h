// Every knob of alignment (engine/align), and what alignment consumes besides the matches.
//
// Levels (docs/alignment.md), run in this order when selected:
//   group   bundle adjustment of each group of `group_size` consecutive instants of a strip,
//           neighbouring groups sharing one instant
//   strip   groups chained through their shared instant
//   plane   strips aligned, one rigid motion on the plane each, to their already aligned
//           neighbour through the cross-strip matches of each group's first, middle and last
//           instants (the bridge-bottom stitching paper, section 3.2)
//   global  one sparse bundle adjustment over every instant with every match: loop closures
//           (cross-strip pairs whose inlier ratio passes `loop_closure_min_inlier_ratio`)
//           included, robust loss, pairs whose residual stays high dropped and the solve
//           repeated
// "chain" stands for the classic pairwise chain: group with two instants per group (so each
// instant is placed from the one before it alone), strip and plane.
// Thread safety: plain values.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/status.h"

namespace soffit {

enum class RobustLoss { kHuber, kCauchy, kNone };

struct AlignOptions {
  bool group = true;
  bool strip = true;
  bool plane = true;
  bool global = true;
  int group_size = 15;  // instants per group, the shared one included (>= 2)

  bool use_lines = true;          // structure-line samples, when given
  bool use_markers = true;        // marker observations, when given
  bool use_loop_closures = true;  // off: the global problem sees only the plane step's pairs
  double loop_closure_min_inlier_ratio = 0.9;

  int max_points_per_pair = 60;  // point pairs per matched pair in the problems
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale_px = 1.0;  // canvas pixels
  double line_sigma_px = 1.0;  // structure-line samples
  double marker_sigma_px = 2.0;
  // A pair whose RMS residual after a solve exceeds max(drop_pair_rms_px, drop_pair_factor x
  // the median pair RMS) is dropped and the solve repeated, at most `max_drop_rounds` times.
  double drop_pair_rms_px = 3.0;
  double drop_pair_factor = 5.0;
  int max_drop_rounds = 3;
  int min_pair_points = 12;  // fewer point pairs and the pair is not used

  int reference_strip = -1;  // strip id the plane step starts from; -1: the first
  int max_iterations = 100;  // per solve
  int threads = 0;           // 0: every core

  // Pose-less input (homographies): the prior on each frame's canvas_from_image, taken about
  // the image centre (cost_functions.h HomographyFramePriorCost). A pinhole camera nearly
  // square-on to a plane makes it a similarity there up to second order in its tilt, so shear
  // and aspect get a tight sigma (dimensionless; a 1 degree tilt makes 1.5e-4); a tilted
  // frame really has perspective, so that gets a loose one (the relative scale change it makes
  // at the half diagonal; 0.05 is about 4 degrees of tilt at a 64 degree field of view).
  double frame_shape_sigma = 1e-4;
  double frame_perspective_sigma = 0.05;
  // Pose-less input: the radial lens terms estimated per camera in the global solve (0: the
  // survey's lens, none in the folder form, held; 1: k1; 2: k1 and k2). Homographies cannot
  // map distorted photos onto each other, so without it the folder form of a survey shot with
  // a real lens misregisters by tens of pixels (docs/alignment.md).
  int lens_terms = 2;
  // With the lens: whether its distortion centre is estimated too (else the principal point,
  // the image centre in the folder form), and its prior sigma as a fraction of the half
  // diagonal (LensCentrePriorCost; 0.02 is 36 px on a 3000 x 2000 frame). Off by default: on
  // the demo survey, whose two rig cameras the folder form makes one camera, a free centre
  // ran 100 px off and the median rose from 4.2 px to 116 px; on a one-camera survey it pays
  // (docs/alignment.md, "The lens").
  bool lens_centre = false;
  double lens_centre_sigma = 0.02;

  // From a comma-separated list such as "group,strip,plane,global" or "chain,global".
  // Errors name the option.
  Status SetLevels(const std::string& list);
  std::vector<std::string> LevelNames() const;  // as the run will report them
  Status Check() const;
};

// A structure line as one image shows it: samples along it, in undistorted pixels.
struct LineSamples {
  int image = 0;  // into Survey::images
  int line = 0;   // into Survey::lines
  std::vector<Eigen::Vector2d> samples;
};

// A marker's centre as one image shows it, in undistorted pixels.
struct MarkerObservation {
  int image = 0;
  int marker = 0;  // into Survey::markers
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
};

}  // namespace soffit
