// Block samples for training from the two kinds of labelled data soffit knows: a folder of
// images with masks (labelled_images.h), and synthetic crack patches (synth_crack_patches.h).
//
// Thread safety: free functions; images are processed in parallel on the caller's TBB arena.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "engine/crack/crack_training.h"
#include "io/status.h"
#include "tools/crack/labelled_images.h"

namespace soffit {

struct DatasetSamples {
  CrackSamples samples;                 // every crack and background block, group = image index
  int64_t label_counts[3] = {0, 0, 0};  // background, crack, ambiguous blocks
  int images = 0;
};

// Reads every image and mask and collects its samples. Fails on the first unreadable file.
Result<DatasetSamples> CollectFolderSamples(const std::vector<LabelledImage>& images,
                                            const CrackSampleOptions& options);

}  // namespace soffit
