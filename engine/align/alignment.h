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
//
// Ownership: plain values. Thread safety: safe to share read-only.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/canvas.h"
#include "io/pose.h"

namespace soffit {

constexpr int kAlignmentFormatVersion = 1;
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
  int loop_closures = 0;  // cross-strip pairs admitted into the global problem
  double seconds = 0;     // wall time of the whole alignment
};

}  // namespace soffit
