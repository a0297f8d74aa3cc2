#include "tools/crack/crack_dataset.h"

#include <tbb/parallel_for.h>

#include <mutex>

namespace soffit {

Result<DatasetSamples> CollectFolderSamples(const std::vector<LabelledImage>& images,
                                            const CrackSampleOptions& options) {
  std::vector<CrackSamples> per_image(images.size());
  std::vector<std::array<int64_t, 3>> counts(images.size(), {0, 0, 0});
  std::mutex error_mutex;
  Status error;
  tbb::parallel_for(size_t{0}, images.size(), [&](size_t i) {
    Result<GreyImage8> grey = ReadGreyImage(images[i].image);
    Result<GreyImage8> mask = grey.ok() ? ReadMaskImage(images[i].mask, grey->width, grey->height)
                                        : Result<GreyImage8>(grey.status());
    if (!mask.ok()) {
      std::lock_guard lock(error_mutex);
      if (error.ok()) error = mask.status();
      return;
    }
    per_image[i] =
        SamplesFromImage(grey->pixels.data(), mask->pixels.data(), grey->width, grey->height,
                         options, static_cast<int32_t>(i), counts[i].data());
  });
  if (!error.ok()) return error;
  DatasetSamples out;
  out.images = static_cast<int>(images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    out.samples.Append(per_image[i]);
    for (int k = 0; k < 3; ++k) out.label_counts[k] += counts[i][k];
  }
  return out;
}

}  // namespace soffit
