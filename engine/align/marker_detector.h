// Finds surveyed circular markers in one photo and measures their centres to a fraction of a
// pixel, so that their total-station positions can fix the survey's scale and position.
//
// The marker is the synthetic survey's and a common printed target (tools/synth/
// synth_surface.h): a black disc of radius r, a white ring from 0.15 r to 0.6 r, a black dot of
// 0.15 r; the centre is the surveyed point. Three concentric circle edges, of known polarity and
// radius ratio, make a signature texture does not produce by chance.
//
// Per frame, given a rough camera pose:
//   1. predict: project each marker (Camera::Project, distorted pixels) and its expected
//      radius (diameter, depth, focal length, the lens's local scale); markers behind the
//      camera, or predicted beyond `search_radius_px` of the frame, are skipped;
//   2. candidates: in a window of `search_radius_px` around each prediction (clipped to the
//      frame; overlapping windows merged), a local-mean threshold of dark against its
//      surroundings; the white ring is a hole of a dark component with a dark component (the
//      dot) near its middle, of the expected size;
//   3. refinement: along the normals of each of the three edges, the sub-pixel centroid of the
//      intensity gradient's peak of the expected polarity (outer: dark to bright going out;
//      ring: bright to dark; dot: dark to bright), as in the paper's normal-vector screening of
//      edge points (papers/004, Section 3.1.2); the points are undistorted
//      (Camera::UndistortPixel) and a direct least-squares ellipse is fitted to each edge with
//      outlier rejection (engine/align/ellipse_fit.h). A candidate must have the ring's and the
//      disc's ellipses (the dot's too, unless motion blur smeared it) with enough edge coverage
//      and a small residual, concentric centres and the design's radius ratios. One whose disc
//      reaches the frame border is a cut marker, never reported;
//   4. identification: a pose error moves all markers of a frame by nearly one shift, so the
//      shift (candidate minus prediction) that explains the most markers, within
//      `consensus_tolerance_px`, assigns candidates to markers. That holds even where the error
//      exceeds half the markers' spacing in pixels, as long as the frame shows more than one;
//      with one, or a tie, the shortest shift wins only if it is clearly the shortest
//      (`ambiguity_ratio`), otherwise the markers are reported ambiguous, not guessed.
//
// The centre: the image of a circle's centre is not the centre of the circle's image under
// perspective; the ellipse centre is off by about f (r / Z)^2 tan(tilt), growing with the
// square of the radius. Because the edge points are undistorted first, the edges are exact
// images of concentric circles under one homography, and the image of their common centre
// follows from two of the conics (ProjectedCentreOfConcentricCircles), with no bias. Near
// fronto-parallel, as on a soffit, the bias is small (0.13 px for a 6 cm marker 1.2 m away
// viewed 5 degrees off its normal) but close-range frames make it matter: on the synthetic
// tiny survey (6 cm markers at 0.26 m, where it is about 7 px x tan(tilt)) the weighted mean
// of the ellipse centres is off by 0.05 px RMS, the projective centre by 0.02 px; at 1.2 m
// both are within 0.01-0.04 px, the projective one up to 0.01 px the noisier. Hence
// `perspective_correction` on by default.
//
// Limits: motion blur approaching the black band's width (0.4 r: about 20 px on a 120 px
// marker) flattens the disc's outer edge below `min_edge_gradient`, and such markers are not
// found (measured on synthetic 3000 x 2000 frames: 17 px of blur detected to 0.09 px, 20-22 px
// missed). Markers must not be tilted beyond about 60 degrees.
//
// Thread safety: DetectMarkers is reentrant and keeps no state; call it for many images at once.
// It runs serially within one call. Memory: per merged window a one-byte mask of the window
// (at most the frame, (2 x (search_radius_px + 1.5 r))^2 bytes for a lone marker: about 2 MB
// with the defaults), and per candidate a float copy of its surroundings (about 25 r^2
// floats); nothing survives the call. The image is borrowed and only read.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "engine/match/gray_image.h"
#include "io/camera.h"
#include "io/pose.h"
#include "io/status.h"
#include "io/survey.h"

namespace soffit {

struct MarkerDetectorOptions {
  // Half-size of the search window around the predicted centre, distorted pixels. Poses from
  // GNSS/odometry may be 0.25 m off along the track: 500 px at 0.5 mm per pixel. Where frames
  // show a single marker, it should stay below half the markers' spacing in pixels (see
  // identification above).
  double search_radius_px = 600;
  // For markers whose diameter_m is 0 (unknown).
  double default_diameter_m = 0.06;
  // The outer radius found may differ from the one the pose predicts by this fraction (the
  // pose's distance is uncertain by a few per cent; this also bounds a wrong size in the
  // survey).
  double size_tolerance = 0.3;

  // The marker design, as fractions of the outer radius, and the relative error allowed on each
  // ratio as measured.
  double ring_ratio = 0.6;  // the white ring's outer edge
  double dot_ratio = 0.15;  // the black dot's edge
  double ratio_tolerance = 0.2;

  // Thresholding: a pixel is dark when it is this many grey levels below the mean of a square
  // of `threshold_block_radii` x the expected radius around it.
  double threshold_offset = 8;
  double threshold_block_radii = 2.5;

  // Edge points: the least gradient magnitude (grey levels per pixel, after a Gaussian of
  // sigma 1 px) that counts as an edge.
  double min_edge_gradient = 6;
  // Robust fit: points farther than max(3 sigma, `outlier_floor_px`) from the ellipse are
  // dropped and the ellipse refitted.
  double outlier_floor_px = 0.5;
  // Each edge needs inlier points on this fraction of its profiles and no gap in angle wider
  // than `max_gap_deg` (a marker partly hidden or smeared is not measured to 0.3 px).
  double min_edge_coverage = 0.7;
  double max_gap_deg = 45;
  // The RMS distance of an edge's points from its ellipse, undistorted pixels.
  double max_ellipse_residual_px = 1.0;
  // The ellipse centres must agree within this fraction of the outer radius (perspective
  // separates them by about (r / Z) tan(tilt) of the radius: at 20 degrees of tilt, 0.04 r for
  // a 6 cm marker 0.26 m away, 0.01 r at 1.2 m).
  double max_centre_spread_radii = 0.05;
  // Pixels kept clear between the disc's edge (with the shortest profile) and the frame border.
  double border_margin_px = 2;
  // Identification. The pose error shifts all markers of a frame alike, up to what its
  // rotation and scale errors add across the frame (1 degree or 3% of scale: some 30 px over a
  // 3000 px frame); candidates within this of a common shift are explained by it.
  double consensus_tolerance_px = 60;
  // When shifts explain equally many markers, the shortest is taken only if the next is at least
  // 1 / ambiguity_ratio times as long; otherwise the frame's markers are ambiguous.
  double ambiguity_ratio = 0.5;
  // Report the projective image of the marker centre (exact under perspective, a little
  // noisier) instead of the weighted mean of the ellipse centres (biased by the tilt; see the
  // header). It falls back to the mean where the conics are too noisy for it.
  bool perspective_correction = true;

  // Field-naming message for the first bad value; Ok when every value is usable.
  Status Check() const;
};

struct MarkerDetection {
  int marker = 0;  // index into the markers passed in
  // Undistorted pixels (Camera::UndistortPixel): what canvas_from_image and bundle adjustment use.
  Eigen::Vector2d centre_undistorted = Eigen::Vector2d::Zero();
  Eigen::Vector2d centre_distorted = Eigen::Vector2d::Zero();     // the same point as recorded
  Eigen::Vector2d predicted_distorted = Eigen::Vector2d::Zero();  // where the pose put it
  double radius_px = 0;            // the outer edge's mean radius sqrt(a b), undistorted
  double expected_radius_px = 0;   // from the pose's depth and the marker's diameter
  double ellipse_residual_px = 0;  // RMS over the fitted edges' inlier points
  double centre_spread_px = 0;     // largest distance between the fitted ellipses' centres
  int edge_points = 0;             // inliers over the edges fitted
  int edges = 3;                   // edges fitted: 2 when the dot was too blurred
};

enum class MarkerOutcome {
  kDetected = 0,
  kBehindCamera,  // the marker is not in front of the camera
  kOutsideFrame,  // predicted farther than the search radius from the frame
  kNotFound,      // no candidate where the frame's common shift puts it
  kCutByBorder,   // its candidate reaches the frame border: not measurable
  kAmbiguous,     // candidates, but no shift clearly better than another
};
const char* MarkerOutcomeName(MarkerOutcome outcome);

// What happened to each marker: for logs, and for tests to tell "not there" from "refused".
struct MarkerAttempt {
  int marker = 0;
  MarkerOutcome outcome = MarkerOutcome::kNotFound;
  Eigen::Vector2d predicted_distorted = Eigen::Vector2d::Zero();  // when in front
  int candidates = 0;  // within the search radius of its prediction and of its size
};

// Detections in marker order. `image` is the recorded (distorted) frame and must match the
// camera's size; `world_from_camera` is the camera's pose estimate (world_from_rig *
// rig_from_camera). `options` must pass Check(), otherwise StatusError is thrown, as it is for
// an image of the wrong size. `attempts`, when given, receives one entry per marker.
std::vector<MarkerDetection> DetectMarkers(const GrayImageView& image, const Camera& camera,
                                           const Pose& world_from_camera,
                                           const std::vector<Marker>& markers,
                                           const MarkerDetectorOptions& options,
                                           std::vector<MarkerAttempt>* attempts = nullptr);

}  // namespace soffit
