// How far an alignment puts image content from where the synthetic truth says it is.
//
// Sampling: an N x N grid over each placed image's recorded pixels (corners included),
// undistorted with the truth camera, is mapped through the truth's canvas_from_image onto the
// truth plane, and, undistorted with the alignment's own lens when it carries one (a
// pose-less alignment: engine/align/alignment.h AlignedLens) or else the truth camera,
// through the solution's onto the alignment's canvas and on to its plane.
// For a posed alignment the solution's plane point goes through the world onto the truth
// plane, so planes that coincide but are parameterised differently (origin, axes) still
// compare; for a pose-less one the plane is nominal and its (u, v) are taken as they are.
// The error of a point is the distance between the two (u, v) in metres, reported in truth
// canvas pixels (metres / truth GSD) and in millimetres.
//
// Two figures, because rough poses fix the whole mosaic's place only up to their noise:
//   absolute      the distances as they are (meaningless for a pose-less alignment, whose
//                 frame is arbitrary; `absolute_meaningful` says which)
//   registration  after the one least-squares 2D transform from solution to truth over all
//                 points has been removed: rigid (rotation + translation) for a posed
//                 alignment, a similarity (with scale) for a pose-less one, whose scale is
//                 arbitrary. Closed form (Umeyama's, in 2D).
// Drift: per image the mean registration error, per strip the least-squares slope of that
// mean against the image's order in the strip, in px per 100 frames.
//
// Thread safety: a pure function; it reads its arguments and allocates its result.
// Memory: one 2D point pair per sample (16 x grid^2 bytes per placed image, twice).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "engine/align/alignment.h"
#include "io/status.h"
#include "tools/synth/synth_truth.h"

namespace soffit {

struct RegistrationOptions {
  int grid = 10;  // samples per image side

  Status Check() const;  // grid >= 2
};

// Order statistics of a set of point errors (linear interpolation between order statistics,
// as numpy's default percentile). All zero for an empty set.
struct ErrorStats {
  int64_t points = 0;
  double rms_px = 0, median_px = 0, p95_px = 0, max_px = 0;  // truth canvas pixels
  double rms_mm = 0, median_mm = 0, p95_mm = 0, max_mm = 0;
};

enum class GaugeKind { kRigid, kSimilarity };
const char* GaugeKindName(GaugeKind kind);  // "rigid", "similarity"

// The removed transform: truth_uv = scale * R(rotation) * solution_uv + translation.
struct GaugeFit {
  GaugeKind kind = GaugeKind::kRigid;
  double rotation_deg = 0;
  double scale = 1;                                         // 1 for a rigid gauge
  Eigen::Vector2d translation_m = Eigen::Vector2d::Zero();  // truth plane metres
};

struct ImageError {
  int index = 0;
  std::string path;
  int strip = 0, order = 0, camera = 0;  // from the truth
  std::string camera_id;
  bool placed = false;
  std::string reason;              // why not placed
  double mean_px = 0, max_px = 0;  // registration error; 0 when unplaced
  double absolute_mean_px = 0;
};

struct StripDrift {
  int strip = 0;
  int images = 0;  // placed images in the strip
  // Least-squares slope of mean_px against order, times 100; 0 when the strip's placed
  // images span fewer than two orders (`defined` false).
  double slope_px_per_100_frames = 0;
  bool defined = false;
};

struct RegistrationReport {
  bool posed = true;
  bool absolute_meaningful = true;  // false for a pose-less alignment
  int grid = 0;
  double truth_gsd_m = 0;
  int images = 0, placed = 0, unplaced = 0;
  ErrorStats absolute;
  ErrorStats registration;
  GaugeFit gauge;
  std::vector<ImageError> per_image;  // every image, survey order
  std::vector<StripDrift> strips;     // by strip id
  // The strip slope of largest magnitude (signed; positive: error grows along the strip).
  double max_drift_slope_px_per_100_frames = 0;
  int max_drift_strip = -1;  // -1 when no strip has a defined slope
};

// Compares `alignment` against `truth`. Images are matched by index, and each pair must have
// the same path; the alignment must list every truth image and at least one must be placed.
// Errors are kInvalidInput with messages "FIELD: what is wrong" (FIELD an alignment field
// path such as images[3].path); the caller prefixes the alignment file's name.
Result<RegistrationReport> EvaluateRegistration(const Alignment& alignment, const SynthTruth& truth,
                                                const RegistrationOptions& options);

// The least-squares transform taking `from` onto `to` (same length, >= 2 points):
// rotation + translation, or with `kSimilarity` also a scale. Exposed for tests.
GaugeFit FitGauge(const std::vector<Eigen::Vector2d>& from, const std::vector<Eigen::Vector2d>& to,
                  GaugeKind kind);
Eigen::Vector2d ApplyGauge(const GaugeFit& gauge, const Eigen::Vector2d& p);

// The statistics of `errors_m` (metres), in pixels of `gsd_m` and millimetres.
ErrorStats ComputeErrorStats(std::vector<double> errors_m, double gsd_m);

}  // namespace soffit
