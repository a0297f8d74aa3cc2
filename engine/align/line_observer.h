// Structure-line observations for the bundle adjustment: where a survey's straight structural
// edges (io/survey.h StructureLine: bevels, joints) really are in one image, as equidistant
// samples in undistorted pixels, found from a pose estimate and the image gradient (the
// bridge-bottom stitching paper's line terms, Eqs. 2-6, need such samples per image).
//
//   1. Predict: the 3D segment is clipped to the half-space in front of the camera and
//      projected with the GIVEN world_from_camera into undistorted pixels, where a straight
//      edge stays straight; clipped to the frame widened by search_radius_px (a line the pose
//      puts just outside may be inside); sampled every spacing_px there; each sample and its
//      local normal are mapped into the recorded (distorted) image.
//   2. Profile: at each sample, the grey-level profile across the line within
//      +-search_radius_px, each value averaged over +-along_half_length_px along the line and
//      the profile smoothed by smoothing_sigma_px; its derivative is the gradient component
//      along the normal. No smoothed copy of the image is made.
//   3. Common offset: the pose error shifts every line of the image by nearly the same
//      amount, so one image translation t is chosen that maximises the summed gradient of all
//      lines' mean profiles at their offsets t . n. Why not per line: structure lines come
//      in close parallel pairs (a bevel's two edges are 50 px apart at 0.5 mm GSD, with
//      opposite polarity), and with 30 px of pose error the other edge is nearer than the
//      right one; it is the neighbouring line, seeing no edge at that offset, that decides.
//   4. Refine: per sample, the strongest gradient of the line's polarity within
//      +-refine_radius_px of the common offset, to sub-pixel by a parabola, then undistorted.
//   5. Fit: a straight line through the refined samples in undistorted pixels by RANSAC and
//      total least squares; samples farther than max_residual_px are dropped, and the whole
//      line when fewer than min_samples or less than min_inlier_fraction of its in-frame
//      samples survive.
//
// Assumptions: the pose error moves a line by at most search_radius_px, and by nearly the
// same amount along it (within refine_radius_px of the common shift); larger rotation errors
// need a better pose first. A line whose partner edge is not in `lines` can be confused with
// it when the pose error exceeds half their spacing.
//
// Thread safety: a pure function; const inputs, no shared state, reentrant (call it for many
// images at once). Memory: per call, about 0.7 KB per sample (its gradient profile) plus
// transient buffers of one profile; the image is the caller's and is only read. Cost: about
// (2 along_half_length_px + 1) x 4 search_radius_px bilinear reads per sample, plus a
// (4 search_radius_px)^2-point search for the common shift.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "engine/match/gray_image.h"
#include "io/camera.h"
#include "io/pose.h"
#include "io/status.h"
#include "io/survey.h"

namespace soffit {

struct LineObserverOptions {
  double spacing_px = 20;  // between samples along the line, undistorted pixels
  // How far the pose may have put a line from where it is, pixels across the line.
  double search_radius_px = 40;
  // Per sample, around the image's common offset: room for the line's own tilt and bow.
  double refine_radius_px = 6;
  // The profile: averaged over +-along_half_length_px along the line (1 px steps), smoothed
  // across it by a Gaussian of smoothing_sigma_px. Averaging along the edge is what tames
  // concrete texture; smoothing across it mostly blunts the edge (on the tiny synthetic
  // survey, sample scatter was 0.35 px at +-3 px and sigma 1, 0.16 px at +-9 and sigma 0.5,
  // 0.45 px at +-3 and sigma 1.5). Keep the average below half the spacing so neighbouring
  // samples stay independent.
  double along_half_length_px = 9;
  double smoothing_sigma_px = 0.5;
  // A refined sample needs a gradient of at least this many grey levels per pixel.
  double min_edge_strength = 1.5;
  // Refined samples keep this far from the frame's border (pixels).
  double border_margin_px = 3;
  // The robust fit: residual bound, and what must survive for the line to count.
  double max_residual_px = 1.5;
  int min_samples = 5;
  double min_inlier_fraction = 0.5;

  // Field-naming message for the first bad value; Ok when every value is usable.
  Status Check() const;
};

// One structure line as one image sees it.
struct LineObservation {
  int line = 0;  // index into the `lines` passed to ObserveLines
  // Refined edge positions in undistorted pixels (Camera::UndistortPixel), in order along
  // the line; only the fit's inliers.
  std::vector<Eigen::Vector2d> samples;
  // The fitted line a x + b y + c = 0 in undistorted pixels, with a^2 + b^2 = 1.
  Eigen::Vector3d fit = Eigen::Vector3d::Zero();
  double rms_px = 0;     // of the samples from the fit
  int in_frame = 0;      // samples where the shifted prediction lies inside the frame
  double offset_px = 0;  // the common shift found along this line's normal (prediction -> edge)
};

// Observes each of `lines` in `image` (the recorded, distorted frame of `camera`, at its full
// size: a mismatch throws), from the pose estimate `world_from_camera`. Lines out of view or
// not found give no observation; the rest come in the order of `lines`. `options` must pass
// Check() (a failed check throws StatusError).
std::vector<LineObservation> ObserveLines(const GrayImageView& image, const Camera& camera,
                                          const Pose& world_from_camera,
                                          const std::vector<StructureLine>& lines,
                                          const LineObserverOptions& options);

}  // namespace soffit
