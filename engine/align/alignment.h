// The result of alignment: where every image lands on the canvas, and the evidence for it.
// This is the in-memory form of alignment.json (docs/alignment-format.md; engine/align/
// alignment_json.h reads and writes it).
//
// Coordinates:
// - `canvas` is the output grid: a plane of the survey (planes[0]) with its extent, the GSD
//   and the size in pixels; canvas pixel (x, y) sits at u = u_min + x * gsd, v = v_min + y * gsd
//   (io/canvas.h).
// - `canvas_from_image` maps *undistorted* image pixels (Camera::UndistortPixel) to canvas
//   pixels, pixel centres at integers, exactly as the synthetic truth's canvas_from_image.
// - For surveys with poses (`posed`), the solved camera and rig poses are world_from_body in
//   the survey's world frame (io/pose.h). For pose-less input `posed` is false, the poses are
//   absent, the canvas plane is a nominal one and its scale is that of the reference image.
// - A pose-less alignment also carries `lenses`: the radial distortion it estimated (or
//   assumed) for each survey camera, since the folder form knows none. Its canvas_from_image
//   maps pixels undistorted by that lens, so whoever applies canvas_from_image takes the
//   camera from AlignedCamera, never straight from the survey. A posed alignment carries no
//   lenses: its cameras are the survey's calibrated ones.
//
// Ownership: plain values. Thread safety: safe to share read-only.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/camera.h"
#include "io/canvas.h"
#include "io/pose.h"

namespace soffit {

constexpr int kAlignmentFormatVersion = 2;  // 2 added `lenses`
constexpr const char* kAlignmentFormat = "soffit-alignment";

// Which pairs of a survey are worth matching, by how the survey was captured.
enum class PairKind : uint8_t {
  kAlong = 0,  // the same strip, within the next few instants
  kRig = 1,    // the same instant, the rig's other camera
  kCross = 2,  // neighbouring strips whose footprints overlap
};
const char* PairKindName(PairKind kind);  // "along", "rig", "cross"
// Inverse of PairKindName; false when `name` is none of them.
bool PairKindFromName(const std::string& name, PairKind* kind);

struct AlignedImage {
  int index = 0;     // into Survey::images
  std::string path;  // as in the manifest
  int camera = 0;
  int strip = 0;
  int order = 0;
  bool placed = false;
  std::string reason;  // why not placed (empty when placed)
  std::optional<Pose> world_from_camera;  // posed surveys only
  std::optional<Pose> world_from_rig;
  Eigen::Matrix3d canvas_from_image = Eigen::Matrix3d::Identity();  // normalised: (2,2) == 1
};

// One matched pair's fit after the final solve, in canvas pixels.
struct PairResidual {
  int a = 0;  // image indices
  int b = 0;
  PairKind kind = PairKind::kAlong;
  int matches = 0;          // point pairs the matcher returned
  double inlier_ratio = 0;  // the matcher's inliers / tentative
  bool used = false;        // took part in the final solve
  std::string dropped;      // why not used (empty when used)
  double rms_px = 0;        // residual of its point pairs under the final poses
  double median_px = 0;
  double max_px = 0;
  // The factor on its match terms' cost that its final fit earns (pair_weight.h's rule,
  // against the median RMS of the used pairs): 1 for a pair fitted like most, less for one
  // the solve trusted less; 0 for an unused pair.
  double weight = 0;
};

// An image or pair left out, with the reason.
struct Dropped {
  std::string what;    // "image 12 (images/s01_f003_c1.jpg)", "pair 3-17"
  std::string reason;
};

// One hierarchy level's solves (a level with many problems, such as "group", sums them).
struct SolverSummary {
  std::string level;  // "group", "strip", "plane", "global", "chain"
  int problems = 0;
  int parameter_blocks = 0;
  int residuals = 0;
  int iterations = 0;
  double initial_cost = 0;
  double final_cost = 0;
  double seconds = 0;
  std::string termination;  // Ceres's message of the last solve, or what the level did
};

// The lens a pose-less alignment solved with, for one survey camera: Camera's radial model
// (Camera::Distort, k1 and k2 on the normalised undistorted radius) with the distortion centre
// at (cx, cy) and the radius normalised by `focal_px` in both axes. The folder form knows no
// focal length, so the aligner normalises by the half diagonal of the frame, which keeps k1
// and k2 of order 0.1 for any image size; k1 of a lens calibrated with focal f reads
// k1 * (focal_px / f)^2 here, k2 * (focal_px / f)^4.
struct AlignedLens {
  int camera = 0;  // into Survey::cameras
  double focal_px = 0;
  double cx = 0, cy = 0;
  double k1 = 0, k2 = 0;
  bool estimated = false;  // false: held at the survey's lens (or none) in the solve
};

struct Alignment {
  std::string survey_name;
  std::string survey_manifest;  // as given to `soffit align`
  bool posed = true;
  std::vector<std::string> levels;  // the hierarchy levels that ran, in order
  CanvasGeometry canvas;
  std::vector<AlignedImage> images;  // one per survey image, in survey order
  std::vector<PairResidual> pairs;
  std::vector<Dropped> dropped;
  std::vector<SolverSummary> solver;
  std::vector<AlignedLens> lenses;  // pose-less only: one per survey camera, in camera order
  int loop_closures = 0;  // cross-strip pairs admitted into the global problem
  double seconds = 0;     // wall time of the whole alignment
};

// The lens `alignment` carries for survey camera `camera`, or null (posed alignments, and
// pose-less ones written before format version 2).
const AlignedLens* LensOf(const Alignment& alignment, int camera);
// `camera` with `lens` in place of its intrinsics (focal, centre, k1, k2; no tangential terms);
// its image size and mounting stay.
Camera WithLens(Camera camera, const AlignedLens& lens);
// The camera whose UndistortPixel feeds `alignment`'s canvas_from_image for images of camera
// `camera`: the survey's camera, with the alignment's lens (focal, centre, k1, k2; no
// tangential terms) in place of its intrinsics when the alignment carries one for it.
// `camera` must index `survey_cameras`.
Camera AlignedCamera(const Alignment& alignment, const std::vector<Camera>& survey_cameras,
                     int camera);
// AlignedCamera for every survey camera, in order.
std::vector<Camera> AlignedCameras(const Alignment& alignment,
                                   const std::vector<Camera>& survey_cameras);

}  // namespace soffit
