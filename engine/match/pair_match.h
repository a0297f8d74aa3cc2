// The outcome of matching one image pair: the homography, its support, and the point pairs
// the bundle adjustment uses.
//
// Direction: `a_from_b` maps B's full-resolution pixels to A's (pixel centres at integers),
//   p_in_a ~ a_from_b * (p_in_b, 1).
// Thread safety: a plain value.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace soffit {

// Where the guided stages' first homography came from.
enum class MatchSeed : uint8_t {
  kNone = 0,       // neither: the pair failed before the guided stages
  kSift = 1,       // SIFT + ratio test + RANSAC on the coarsest level
  kPredicted = 2,  // the caller's predicted homography (SIFT found too little)
};
const char* MatchSeedName(MatchSeed seed);  // "none", "sift", "predicted"

enum class LevelMethod : uint8_t {
  kSift = 1,    // descriptor matching (coarsest level only)
  kGuided = 2,  // corners searched by NCC around the predicted position
};

struct LevelStats {
  int level = 0;     // 0 = full resolution
  double scale = 1;  // full-resolution pixels per level pixel
  LevelMethod method = LevelMethod::kGuided;
  bool accepted = false;  // the level's homography was kept
  int tentative = 0;      // ratio-test or NCC matches that went into RANSAC
  int inliers = 0;
  double rms_px = 0;      // inlier transfer error, level pixels
  int search_radius = 0;  // guided window radius, level pixels (0 for SIFT)
};

struct PointPair {
  Eigen::Vector2d point_in_a;  // full-resolution pixels
  Eigen::Vector2d point_in_b;
  float ncc = 0;  // the correlation that accepted it
};

struct PairMatch {
  bool ok = false;
  std::string failure;  // why not ok: one line, for logs and the CLI
  MatchSeed seed = MatchSeed::kNone;
  Eigen::Matrix3d a_from_b = Eigen::Matrix3d::Identity();  // normalised: (2, 2) == 1
  int inliers = 0;          // full-resolution inliers (== pairs.size())
  int tentative = 0;        // full-resolution NCC matches before RANSAC
  double inlier_ratio = 0;  // inliers / tentative
  double rms_px = 0;        // full-resolution inlier transfer error, pixels
  std::vector<PointPair> pairs;
  std::vector<LevelStats> levels;    // in the order run: coarsest first
  uint64_t options_fingerprint = 0;  // MatchOptions::MatchFingerprint() of the matcher
};

}  // namespace soffit
