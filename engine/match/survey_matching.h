// Matching a whole survey: which pairs to match, from the capture structure only, and the
// driver that matches them in bounded memory, reusing the feature store.
//
// Pairs (never all pairs):
//   along  the same strip, the next `along_neighbours` instants (every camera whose predicted
//          footprint overlaps)
//   rig    the same instant, the rig's other cameras
//   cross  neighbouring strips (ids differing by 1) whose footprints, inflated by the rough
//          poses' uncertainty, overlap
// With rough poses, footprints come from them; each pair carries the predicted homography
// (undistorted pixels, B -> A) that the matcher falls back on when SIFT finds too little.
// Without poses (folder form), along and rig pairs come from the order alone and cross pairs
// from a coarse pass over SIFT features of the coarsest level (see MatchSurvey).
//
// Pixels: the driver undistorts every image (Camera::UndistortPixel, same K) before building
// its pyramid, so every PointPair of a SurveyMatch is in *undistorted* pixels, the space of
// canvas_from_image. Features in the store are those of the undistorted image.
//
// Memory: at most `max_pyramids` image pyramids are held at once (an LRU over pairs processed
// in capture order), plus each kept pair's point pairs (at most `max_points_per_pair`).
// Thread safety: free functions; MatchSurvey runs pairs in parallel on TBB's pool.
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "engine/align/alignment.h"
#include "engine/match/feature_store.h"
#include "engine/match/match_options.h"
#include "engine/match/pair_match.h"
#include "io/progress.h"
#include "io/status.h"
#include "io/survey.h"

namespace soffit {

struct PairPlanOptions {
  int along_neighbours = 2;  // instants ahead in the strip
  bool rig = true;
  bool cross = true;
  // Footprints are grown by this many sigmas of the rough position uncertainty before the
  // overlap test, so an uncertain pose does not lose its true neighbours.
  double footprint_sigmas = 2.0;
  // A candidate is kept when the grown footprints overlap by at least this fraction of the
  // smaller footprint's area.
  double min_overlap = 0.05;
};

struct SurveyPair {
  int a = 0;  // image indices into Survey::images, a < b
  int b = 0;
  PairKind kind = PairKind::kAlong;
  std::optional<Eigen::Matrix3d> predicted_a_from_b;  // undistorted pixels; posed surveys
  double predicted_overlap = 0;  // fraction of the smaller footprint; 0 when unposed
};

// The candidate pairs of a survey, sorted by (a, b). Posed surveys use the footprints; folder
// surveys get along and rig pairs only (cross pairs come from MatchSurvey's coarse pass).
std::vector<SurveyPair> PlanSurveyPairs(const Survey& survey, const PairPlanOptions& options);

struct SurveyMatchOptions {
  MatchOptions match;
  PairPlanOptions plan;
  int max_pyramids = 24;          // image pyramids held at once
  int max_points_per_pair = 300;  // kept point pairs, spread over the overlap
  // Folder form: per image, how many images of each neighbouring strip the coarse pass
  // proposes (best SIFT ratio-test match counts first).
  int coarse_cross_candidates = 3;
};

struct SurveyMatch {
  SurveyPair pair;
  PairMatch match;  // match.pairs subsampled to max_points_per_pair; undistorted pixels
};

struct SurveyMatches {
  std::vector<SurveyMatch> matches;  // every planned pair, ok or not, sorted by (a, b)
  int reused = 0;                    // pairs read back from the store
  int failed = 0;                    // pairs with match.ok == false
};

// Matches every pair of PlanSurveyPairs (plus, without poses, the coarse pass's cross pairs).
// `store` keeps features and matches so a rerun reuses them; keys are the image files'
// absolute paths with size and modification time. An unreadable image is an error naming it.
Result<SurveyMatches> MatchSurvey(const Survey& survey, const SurveyMatchOptions& options,
                                  const FeatureStore& store, Progress* progress);

}  // namespace soffit
