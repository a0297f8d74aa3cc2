// How crack detection is scored: block-level confusion counts (accuracy, sensitivity,
// precision, as the crack-detection paper's Tables I-V) and pixel-level precision, recall and
// F1 of a crack mask against a truth mask, strictly and with a distance tolerance.
//
// Pixel tolerance (the usual crack-benchmark convention): a detected pixel is correct when a
// truth pixel lies within `tolerance` pixels (Euclidean) of it, and a truth pixel is found
// when a detected pixel lies within `tolerance` of it; precision and recall count those, and
// F1 is their harmonic mean. Tolerance 0 is the strict pixel-for-pixel score. Counts add up
// over images (micro-average), so big images weigh more than small ones.
//
// Thread safety: plain values and pure functions.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

namespace soffit {

struct BlockConfusion {
  int64_t tp = 0, fp = 0, tn = 0, fn = 0;

  void Add(bool truth, bool predicted);
  BlockConfusion& operator+=(const BlockConfusion& o);
  int64_t total() const { return tp + fp + tn + fn; }
  double accuracy() const;
  double sensitivity() const;  // recall of the crack class
  double precision() const;
  double specificity() const;
  double balanced_accuracy() const { return 0.5 * (sensitivity() + specificity()); }
  nlohmann::json ToJson() const;
};

struct PixelScore {
  int64_t detected = 0;          // pixels the detector marked
  int64_t truth = 0;             // truth crack pixels
  int64_t detected_correct = 0;  // detected pixels within tolerance of truth
  int64_t truth_found = 0;       // truth pixels within tolerance of a detection

  PixelScore& operator+=(const PixelScore& o);
  double precision() const;
  double recall() const;
  double f1() const;
  nlohmann::json ToJson() const;
};

// Scores `detected` against `truth` (both width x height, rows `stride` bytes apart, 0 =
// packed). Tolerance in pixels (0 = strict). Truth 255 is crack; any other non-zero value is
// "uncertain" (a crack too faint to call): a detection there is not a false alarm, and
// missing it is not a miss. A 0/255 mask is scored plainly.
PixelScore ScorePixels(const uint8_t* detected, const uint8_t* truth, int width, int height,
                       double tolerance, int64_t stride = 0);

}  // namespace soffit
