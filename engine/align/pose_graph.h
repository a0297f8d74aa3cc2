// The posed survey as the solver sees it: rig instants with their pose state, and the
// observations that tie them (point pairs, structure-line samples, markers) as camera rays.
// The hierarchy (survey_aligner.cpp) builds and solves Ceres problems over subsets of it.
//
// Pose state per instant (cost_functions.h): world_from_rig.rotation = exp(w) * r0,
// position = t; `pose` = (w, t). Fold() moves w into r0 after a solve.
// Ownership: the graph copies what it needs from the survey and matches; states are plain
// vectors the caller owns, so parallel solves work on their own copies.
// Thread safety: const members are reentrant; Solve() touches only the state it is given.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/align/align_options.h"
#include "engine/align/alignment.h"
#include "engine/align/cost_functions.h"
#include "engine/align/rigid_2d.h"
#include "engine/match/survey_matching.h"
#include "io/pose.h"
#include "io/survey.h"

namespace soffit {

struct RigState {
  Eigen::Matrix3d r0 = Eigen::Matrix3d::Identity();
  double pose[6] = {0, 0, 0, 0, 0, 0};

  Pose world_from_rig() const;
  void Fold();  // r0 = exp(w) * r0, w = 0
  static RigState From(const Pose& world_from_rig);
};

struct InstantInfo {
  int strip = 0;
  int order = 0;
  std::vector<int> images;
  PoseEstimate rough;
};

struct PairObservations {
  int match = 0;  // index into SurveyMatches::matches
  int a = 0, b = 0;
  int instant_a = 0, instant_b = 0;
  PairKind kind = PairKind::kAlong;
  double inlier_ratio = 0;
  int matched_points = 0;  // the matcher's inliers
  std::vector<Eigen::Vector3d> rays_a, rays_b;  // K^-1 (x, y, 1), camera frames
  bool usable = false;
  std::string unusable;  // why not, when !usable
};

struct LineRays {
  int image = 0;
  int line = 0;
  std::vector<Eigen::Vector3d> rays;
};

struct MarkerRay {
  int image = 0;
  int marker = 0;
  Eigen::Vector3d ray;
};

struct PairFit {
  double rms_px = 0, median_px = 0, max_px = 0;
};

struct DroppedPair {
  int pair = 0;
  std::string reason;
};

// Which parts of the graph one Ceres problem holds.
struct SolveSpec {
  std::string level;
  std::vector<int> instants;  // pose blocks; pairs with both instants here are included
  std::vector<char> pair_allowed;  // per pair (empty: every usable pair)
  // Per pair, the factor on its match terms' cost (empty: 1 each). Solve() sets it from the
  // pairs' fits between rounds (PairWeight in pose_graph.cpp).
  std::vector<double> pair_weight;
  bool lines = false;
  bool markers = false;
  bool priors = true;
  bool sparse = false;  // sparse Cholesky (large problems) instead of dense
  int threads = 1;
};

class PoseGraph {
 public:
  PoseGraph(const Survey& survey, const SurveyMatches& matches, const AlignOptions& options,
            const std::vector<LineSamples>& lines, const std::vector<MarkerObservation>& markers);

  const Survey& survey() const { return *survey_; }
  const PlaneFrame& plane() const { return plane_; }
  const std::vector<InstantInfo>& instants() const { return instants_; }
  int instant_of_image(int image) const { return instant_of_image_[image]; }
  const std::vector<PairObservations>& pairs() const { return pairs_; }
  std::vector<PairObservations>& mutable_pairs() { return pairs_; }

  std::vector<RigState> RoughState() const;

  // Canvas pixel where `ray` of `image` meets the plane under `state`.
  Eigen::Vector2d CanvasPoint(const std::vector<RigState>& state, int image,
                              const Eigen::Vector3d& ray) const;
  // A 3x3 grid over the image's undistorted frame, as rays: for fitting rigid motions.
  std::vector<Eigen::Vector3d> GridRays(int image) const;
  PairFit FitOf(const std::vector<RigState>& state, int pair) const;

  // Moves an instant by a rigid motion of the canvas plane (canvas pixels).
  void ApplyPlaneMotion(const Rigid2d& motion, RigState* state) const;

  // Builds and solves one problem; leaves out pairs whose residual stays high and solves
  // again, appending them with the reason to `dropped`; then weights each pair that fits far
  // worse than the median pair less (pair_weight.h), and solves again while a weight moves by
  // more than a fifth (both within options.max_drop_rounds). Returns the summary of all rounds.
  // Const, so that groups can be solved in parallel on their own states; the caller applies
  // the drops with MarkDropped() afterwards.
  SolverSummary Solve(const SolveSpec& spec, std::vector<RigState>* state,
                      std::vector<DroppedPair>* dropped) const;
  void MarkDropped(const std::vector<DroppedPair>& dropped);

 private:
  SolverSummary SolveOnce(const SolveSpec& spec, std::vector<RigState>* state, bool robust) const;

  const Survey* survey_;
  AlignOptions options_;
  PlaneFrame plane_;
  std::vector<InstantInfo> instants_;
  std::vector<int> instant_of_image_;
  std::vector<PairObservations> pairs_;
  std::vector<LineRays> lines_;
  std::vector<MarkerRay> markers_;
};

}  // namespace soffit
