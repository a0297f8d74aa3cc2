#include "engine/crack/crack_training.h"

namespace soffit {

CrackSamples SamplesFromImage(const uint8_t* grey, const uint8_t* truth, int width, int height,
                              const CrackSampleOptions& o, int32_t group, int64_t counts[3]) {
  const std::vector<CrackBlock> blocks = AnalyzeImage(grey, width, height, width, o.features);
  const std::vector<BlockLabel> labels =
      LabelBlocks(blocks, o.features.block_size, truth, width, height, width, o.labels);
  CrackSamples samples;
  for (size_t i = 0; i < blocks.size(); ++i) {
    if (counts != nullptr) ++counts[static_cast<int>(labels[i])];
    if (labels[i] == BlockLabel::kAmbiguous || !blocks[i].features.valid) continue;
    samples.Add(blocks[i].features.values, labels[i] == BlockLabel::kCrack, group);
  }
  return samples;
}

ImageCrackScore EvaluateImage(const uint8_t* grey, const uint8_t* truth, int width, int height,
                              const CrackClassifier& classifier, const CrackDetectOptions& o,
                              const BlockLabelOptions& label_options, double tolerance_px,
                              std::vector<uint8_t>* mask_out) {
  std::vector<CrackBlock> blocks = AnalyzeImage(grey, width, height, width, o.features);
  ClassifyImageBlocks(classifier, o.high(classifier), o.low(classifier), o.hysteresis_steps, width,
                      height, o.features.block_size, &blocks);
  const std::vector<BlockLabel> labels =
      LabelBlocks(blocks, o.features.block_size, truth, width, height, width, label_options);
  ImageCrackScore s;
  for (size_t i = 0; i < blocks.size(); ++i) {
    if (labels[i] == BlockLabel::kAmbiguous) {
      ++s.ambiguous_blocks;
      continue;
    }
    s.blocks.Add(labels[i] == BlockLabel::kCrack, blocks[i].crack);
  }
  std::vector<uint8_t> mask = RenderImageMask(blocks, o.features.block_size, width, height, o.mask);
  s.strict = ScorePixels(mask.data(), truth, width, height, 0);
  s.tolerant = ScorePixels(mask.data(), truth, width, height, tolerance_px);
  if (mask_out != nullptr) *mask_out = std::move(mask);
  return s;
}

}  // namespace soffit
