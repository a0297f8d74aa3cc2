// Labelled images to classifier samples, and a detector's scores on a labelled image: the
// engine half of `soffit crack-train` and `soffit crack-eval` (the tools read the files).
//
// Thread safety: pure functions (they run blocks in parallel on the caller's TBB arena).
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "engine/crack/crack_detector.h"
#include "engine/crack/crack_metrics.h"

namespace soffit {

struct CrackSampleOptions {
  CrackFeatureOptions features;
  BlockLabelOptions labels;
};

// The crack and background blocks of one labelled image (ambiguous blocks left out), with
// `group` as their group. Counts of each label go to *counts (indexed by BlockLabel) if given.
CrackSamples SamplesFromImage(const uint8_t* grey, const uint8_t* truth, int width, int height,
                              const CrackSampleOptions& options, int32_t group,
                              int64_t counts[3] = nullptr);

struct CrackDetectOptions {
  CrackFeatureOptions features;
  CrackMaskOptions mask;
  double threshold = -1;      // < 0: the model's
  double low_threshold = -1;  // < 0: the model's (hysteresis; see ApplyHysteresis)
  int hysteresis_steps = 3;   // blocks a crack may grow through low-score blocks

  double high(const CrackClassifier& c) const { return threshold >= 0 ? threshold : c.threshold(); }
  double low(const CrackClassifier& c) const {
    return std::min(high(c), low_threshold >= 0 ? low_threshold : c.low_threshold());
  }
};

struct ImageCrackScore {
  BlockConfusion blocks;  // on the crack and background blocks (ambiguous left out)
  int64_t ambiguous_blocks = 0;
  PixelScore strict;    // tolerance 0
  PixelScore tolerant;  // tolerance `tolerance_px`
};

// Detects cracks in a labelled image and scores blocks and pixels. `mask_out`, if given,
// receives the detected mask (width * height, 0/255).
ImageCrackScore EvaluateImage(const uint8_t* grey, const uint8_t* truth, int width, int height,
                              const CrackClassifier& classifier, const CrackDetectOptions& options,
                              const BlockLabelOptions& labels, double tolerance_px,
                              std::vector<uint8_t>* mask_out = nullptr);

}  // namespace soffit
