// How much a matched pair's terms count in the next solve, from how well the last one
// fitted it. Shared by the posed (pose_graph) and the pose-less (homography_aligner) solves.
//
// Why: every pair's matches were weighted alike, so a pair whose points are much noisier
// than the rest (a motion-blurred frame's smeared corners) moved its well-matched neighbours
// as hard as they moved it. On the demo survey's folder form (its distortion-free twin) the two
// blurred instants alone took the median registration error from 0.23 px to 0.45 px, through
// frame scales 250 ppm off around them. A pair whose RMS residual is above a trusted level,
// kTrustedRatio times the median pair's or kTrustedRmsPx if more, gets the inverse of its
// variance relative to that level, (trusted / rms)^2; the rest keep 1. So the weighting never
// trusts a pair more than the plain solve did, and leaves the ordinary spread of good pairs
// alone (weighting every pair above the median cost the demo survey's clean, selected frames a
// tenth of their accuracy). The floor keeps a pair that a wrong solve fitted badly from losing
// all say.
//
// Thread safety: pure functions and constants.
#pragma once

#include <algorithm>
#include <utility>
#include <vector>

#include "engine/align/alignment.h"

namespace soffit {

// The middle element (of an even count the higher of the two middle ones), 0 of none: the
// median the pair rules (these weights, the solves' drop limits) are taken against.
inline double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

constexpr double kMinPairWeight = 0.01;
constexpr double kTrustedRatio = 2.0;  // pairs up to this times the median RMS keep weight 1
// ...and pairs up to this RMS (pixels) whatever the median: on noise-free or nearly noise-free
// matches the median is round-off, and weighting by ratios of round-off left solves short of
// converging (0.06 px off on exact matches).
constexpr double kTrustedRmsPx = 0.25;
// A solve is repeated with new weights while some pair's weight moves by more than this,
// relative to its last (within the solve's drop rounds).
constexpr double kReweightChange = 0.2;

// `rms`: the pair's RMS residual after the last solve; `median`: the median pair's (canvas
// pixels, which the solves keep close to image pixels). Returns the factor on the pair's
// cost, in [kMinPairWeight, 1].
inline double PairWeight(double rms, double median) {
  const double trusted = std::max(kTrustedRatio * median, kTrustedRmsPx);
  if (!(rms > trusted)) return 1.0;
  return std::max(kMinPairWeight, (trusted / rms) * (trusted / rms));
}

// Sets every pair's reported `weight` from its final fit: PairWeight against the median RMS
// of the used pairs, 0 for an unused one.
inline void SetReportedWeights(std::vector<PairResidual>* pairs) {
  std::vector<double> rms;
  for (const PairResidual& p : *pairs) {
    if (p.used) rms.push_back(p.rms_px);
  }
  const double median = Median(std::move(rms));
  for (PairResidual& p : *pairs) p.weight = p.used ? PairWeight(p.rms_px, median) : 0.0;
}

}  // namespace soffit
