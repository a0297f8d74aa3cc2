// Matching a whole survey: which pairs to match, from the capture structure only, and the
// driver that matches them in bounded memory, reusing the feature store.
//
// Pairs (never all pairs):
//   along  the same strip, the next `along_neighbours` instants (every camera whose predicted
//          footprint overlaps)
//   rig    the same instant, the rig's other cameras
//   cross  neighbouring strips (ids differing by 1) whose footprints, inflated by the rough
//          poses' uncertainty, overlap
// An instant is one distinct `order` of a strip; "the next N instants" counts the orders that
// occur in the strip, so a gap in the numbering does not cut a strip in two. A near-duplicate
// instant counts as one, so a survey with many of them wants a larger `along_neighbours`.
// With rough poses, footprints come from them; each pair carries the predicted homography
// (undistorted pixels, B -> A) that the matcher falls back on when SIFT finds too little.
// Without poses (folder form), along and rig pairs come from the order alone and cross pairs
// from a coarse pass over SIFT features of the coarsest level (see MatchSurvey).
//
// Pixels: the driver undistorts every image (cv::remap through Camera::DistortPixel, same size
// and K) before building its pyramid, so every PointPair of a SurveyMatch is in *undistorted*
// pixels, the space of canvas_from_image. Features in the store are those of the undistorted
// image, under a key that names the lens model (FileStoreKey + "@undistorted-HASH"); an image
// whose camera has no distortion uses FileStoreKey alone and shares `soffit match`'s files.
//
// Memory: at most `max_pyramids` image pyramids (each 1.33x its image, with the image's
// features, ~250 KiB) are held at once, an LRU over pairs processed in sweep order (below);
// plus one remap table per distorted camera (6 bytes per pixel), each kept pair's point pairs
// (at most `max_points_per_pair`, 48 bytes each: two Eigen::Vector2d and a float, 16-byte
// aligned) and, in the folder form's coarse pass, the capped descriptors of two strips
// (`coarse_max_features` x 128 bytes per image). While an image loads, its task also holds
// the decoded and the undistorted frame (2 bytes per pixel).
// Thread safety: free functions without shared state; MatchSurvey runs image loads and pairs
// in parallel on TBB's pool; one MatchSurvey per store at a time is the supported use (two
// would only repeat each other's work: every store write is atomic).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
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
  int along_neighbours = 2;  // instants ahead in the strip (0: no along pairs)
  bool rig = true;
  bool cross = true;
  // Footprints are grown by this many sigmas of the rough pose uncertainty (position, and
  // attitude times the distance to the plane) before the overlap test, so an uncertain pose
  // does not lose its true neighbours.
  double footprint_sigmas = 2.0;
  // A candidate is kept when the grown footprints' intersection covers at least this
  // fraction of the smaller (ungrown) footprint's area.
  double min_overlap = 0.05;

  Status Check() const;  // names the first bad field
};

struct SurveyPair {
  int a = 0;  // image indices into Survey::images, a < b
  int b = 0;
  PairKind kind = PairKind::kAlong;
  // Undistorted pixels. Posed surveys: from the rough poses. Folder form: cross pairs of the
  // coarse pass carry its homography (SurveyMatchOptions::coarse_seed); others none.
  std::optional<Eigen::Matrix3d> predicted_a_from_b;
  // Overlap of the rough (ungrown) footprints, as a fraction of the smaller one; it may be 0
  // for a pair kept only because of the poses' uncertainty. 0 when unposed.
  double predicted_overlap = 0;
};

// The candidate pairs of a survey, sorted by (a, b). Posed surveys use the footprints; folder
// surveys get along and rig pairs only (cross pairs come from MatchSurvey's coarse pass).
//
// Posed: an image's footprint is its undistorted frame's rectangle mapped onto the canvas
// through CanvasFromImage with the rough pose (an exact quadrilateral), grown by the
// Minkowski sum with the uncertainty rectangle; overlaps are areas of convex-polygon
// intersections. Candidates come from a uniform grid over the grown footprints' bounding
// boxes (cells the median footprint's size), so the cost is O(n) plus the candidates, not
// O(n^2): 0.2 s for 9,600 images (81,000 pairs). An image whose frame does not land on the plane in
// front of the camera (a corner ray misses it) or lands 64x the median footprint size (grazing
// view) gets no pairs. Unposed: along pairs with the same camera at the next `along_neighbours`
// instants and with the other cameras at the next instant; rig pairs between all cameras of an
// instant. Throws StatusError when `options` fail Check().
std::vector<SurveyPair> PlanSurveyPairs(const Survey& survey, const PairPlanOptions& options);

struct SurveyMatchOptions {
  MatchOptions match;
  PairPlanOptions plan;
  // Image pyramids held at once (>= 2). Pairs are swept along the survey's long axis (posed)
  // or in capture order (unposed), so the working set spans every strip at the sweep line:
  // about strips x cameras x (instants a pair reaches) images. Fewer only costs re-reads
  // (SurveyMatches::images_loaded), never correctness.
  int max_pyramids = 24;
  // Kept point pairs per match, spread over the overlap (best NCC per grid cell, then the
  // next best); the store keeps the full match. 0 keeps them all.
  int max_points_per_pair = 300;
  // Folder form: per image, how many images of each neighbouring strip the coarse pass
  // proposes (best match counts first). 0 turns the coarse pass off.
  int coarse_cross_candidates = 3;
  // Coarse pass: the first this many SIFT descriptors of an image (the extractor orders them
  // best first in every grid cell, so a prefix stays spread over the frame).
  int coarse_max_features = 256;
  // Coarse pass: the match count is the number of ratio-test matches consistent with one
  // homography (RANSAC); fewer than this and the image is no candidate. Unrelated images give
  // tens of ratio-test matches by chance but almost no consistent ones.
  int coarse_min_matches = 8;
  // Coarse pass: hand the pass's homography to the matcher as the pair's prediction (for
  // when the matcher's own SIFT stage trusts too few inliers, as on bland concrete). The
  // guided levels still have to confirm it at full resolution.
  bool coarse_seed = true;

  Status Check() const;  // names the first bad field
};

struct SurveyMatch {
  SurveyPair pair;
  // match.pairs subsampled to max_points_per_pair; undistorted pixels. match.inliers stays
  // the full match's inlier count (the evidence), so it may exceed match.pairs.size().
  PairMatch match;
};

struct SurveyMatches {
  std::vector<SurveyMatch> matches;  // every planned pair, ok or not, sorted by (a, b)
  int reused = 0;                    // pairs read back from the store
  int failed = 0;                    // pairs with match.ok == false
  int images_loaded = 0;  // image reads (decode, undistort, pyramid, features) this run made
  int peak_pyramids = 0;  // most pyramids held at once (<= max_pyramids)
};

// The store key MatchSurvey files an image's features and matches under: FileStoreKey(file),
// plus "@undistorted-" and a hash of the lens model when the camera has distortion (so a
// recalibration never reuses features of the old undistortion). Stats the file only.
std::string SurveyImageKey(const SurveyImage& image, const Camera& camera);

// Matches every pair of PlanSurveyPairs (plus, without poses, the coarse pass's cross pairs).
// `store` keeps features and matches so a rerun reuses them; keys are the image files'
// absolute paths with size and modification time (and the lens model, above). A stored
// match, ok or not, is reused as it is: the predicted homography is not part of its key.
// A missing or unreadable image, or one whose size is not its camera's, is an error naming
// it; so is a store that cannot be written. Pairs that do not match are values (ok false).
//
// Folder form: every image's features are extracted (or read back) first; then, strip pair by
// strip pair, each image's coarse descriptors are matched against those of every image in
// the neighbouring strips (Lowe's ratio test, then RANSAC); each image proposes its
// `coarse_cross_candidates` best partners per neighbouring strip with at least
// `coarse_min_matches`. Those pairs are matched like the others, seeded (when `coarse_seed`)
// by the pass's homography, which SurveyPair::predicted_a_from_b then carries.
// The pass costs one descriptor matching per image pair of neighbouring strips.
//
// `progress` (may be null): MatchSurvey sets its total to the number of pairs once known and
// advances it by one per pair reused or matched.
Result<SurveyMatches> MatchSurvey(const Survey& survey, const SurveyMatchOptions& options,
                                  const FeatureStore& store, Progress* progress);

// Matches exactly `pairs` (no planning, no coarse pass), in the same bounded-memory sweep.
// For a second chance: a stored match that failed is not reused but matched again with the
// pair's prediction (from a first solve, say, far closer than the rough poses); stored
// successes are reused. The result's matches are in the order of `pairs`.
Result<SurveyMatches> MatchSurveyPairs(const Survey& survey, const SurveyMatchOptions& options,
                                       const FeatureStore& store,
                                       const std::vector<SurveyPair>& pairs, Progress* progress);

}  // namespace soffit
