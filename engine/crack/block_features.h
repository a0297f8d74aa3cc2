// The STRUM appearance vector of one block (the crack-detection paper, Section II).
//
// For a block of the canvas (block_size x block_size pixels, clipped at the canvas edge):
//   1. the pixels at or below the block's `percentile` (10th) of pyramid value are fitted with
//      a RANSAC line (ransac_line.h), the *pyramid line*; a second RANSAC line is fitted to the
//      pixels at or below the same percentile of intensity, the *intensity line*;
//   2. each line is cut to the block (the chord between the pixel centres on the block's
//      border) and sampled every pixel or less along its length, bilinearly;
//   3. the features, in this order (CrackFeature):
//        along the intensity line: mean intensity mu_i, intensity standard deviation sigma_i,
//        mean gradient magnitude mu_g (central differences), its standard deviation sigma_g,
//        ratio r_i of mu_i to the block's mean intensity;
//        along the pyramid line: the maximum L_max and minimum L_min over Laplacian levels
//        1-3 and over the samples, and the means mu_L1, mu_L2, mu_L3 of each level.
//      Ten values. The paper's classifier input (its Tables III-V, "9x1 feature vector") is
//      F1 = (mu_i, mu_g, sigma_g, r_i) with F2 = (L_max, L_min, mu_L1, mu_L2, mu_L3): sigma_i
//      is computed, tested and selectable but not part of that vector (FeatureSet).
//   4. a crack width estimate on the pyramid line: at each sample the intensity profile
//      across the line is walked outwards from its minimum until it is back half way to the
//      block's median intensity (full width at half depth); the median over the samples,
//      clamped to [1, max_width_px].
// Coordinates are block-local (pixel centres at integers), so the result depends only on the
// block's pixels and its neighbourhood, not on where a tile cut the canvas.
//
// Thread safety: pure functions. Memory: a few kilobytes of scratch per call.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/crack/crack_planes.h"
#include "engine/crack/ransac_line.h"
#include "io/status.h"

namespace soffit {

enum CrackFeature {
  kMeanIntensity = 0,
  kIntensityStd,
  kMeanGradient,
  kGradientStd,
  kIntensityRatio,
  kPyramidMax,
  kPyramidMin,
  kLevel1Mean,
  kLevel2Mean,
  kLevel3Mean,
  kCrackFeatureCount
};

// "mu_i", "sigma_i", ... for files and reports.
const char* CrackFeatureName(int feature);

// Which of the ten values a classifier sees.
enum class FeatureSet {
  kStrum9,  // the paper's 9x1 vector: every feature but sigma_i (default)
  kAll10,   // all ten
};
const char* FeatureSetName(FeatureSet set);
Result<FeatureSet> ParseFeatureSet(const std::string& name);
std::vector<int> FeatureIndices(FeatureSet set);

// A segment in block-local pixel coordinates.
struct CrackSegment {
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  float length() const;
};

struct BlockFeatures {
  bool valid = false;  // false when a line could not be fitted (a flat block)
  std::array<float, kCrackFeatureCount> values{};
  CrackSegment pyramid_line;    // what the crack mask draws
  CrackSegment intensity_line;  // what the intensity features are measured along
  float width_px = 1;
};

struct CrackFeatureOptions {
  int block_size = 15;  // px
  double percentile = 0.10;
  RansacLineOptions ransac;
  double max_width_px = 12;  // also the reach of the width profiles past the line

  Status Check() const;
};

// The features of the block whose top-left pixel is (x0, y0) in `planes` and whose size is
// bw x bh (at most block_size each; smaller at the canvas edge). The planes must hold the
// block plus max_width_px + 2 pixels around it. `seed` drives RANSAC when it samples; pass a
// function of the block's canvas position so the result does not depend on the tiling.
BlockFeatures ComputeBlockFeatures(const CrackPlanes& planes, int x0, int y0, int bw, int bh,
                                   const CrackFeatureOptions& options, uint64_t seed);

// A seed for the block at canvas block coordinates (bx, by).
uint64_t BlockSeed(int64_t bx, int64_t by);

}  // namespace soffit
