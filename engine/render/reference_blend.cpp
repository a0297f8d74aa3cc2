#include "engine/render/reference_blend.h"

#include "engine/check.h"

namespace soffit {

ReferenceBlender::ReferenceBlender(int bands) : bands_(bands) {
  SOFFIT_CHECK(bands >= 0 && bands <= 10, "bands must be in [0, 10], got " << bands);
}

void ReferenceBlend(int bands, int64_t origin_x, int64_t origin_y, int width, int height,
                    const std::vector<BlendLayer>& layers, float* out_rgb, float* out_alpha) {
  SOFFIT_CHECK(bands >= 0 && bands <= 10, "bands must be in [0, 10], got " << bands);
  const int64_t m = int64_t{1} << bands;
  SOFFIT_CHECK(origin_x % m == 0 && origin_y % m == 0, "blend region origin ("
                                                           << origin_x << ", " << origin_y
                                                           << ") is not a multiple of 2^" << bands);
  SOFFIT_CHECK(width >= 0 && height >= 0, "negative region size");
  const int64_t n = int64_t{width} * height;
  for (const BlendLayer& l : layers) {
    SOFFIT_CHECK(l.rgb != nullptr && l.weight != nullptr && l.valid != nullptr,
                 "a blend layer lacks rgb, weight or valid");
  }
  for (int64_t k = 0; k < n; ++k) {
    double sum[3] = {0, 0, 0}, wsum = 0, mean[3] = {0, 0, 0};
    int count = 0;
    for (const BlendLayer& l : layers) {
      if (l.valid[k] == 0) continue;
      const float* p = l.rgb + 3 * k;
      const double w = l.weight[k];
      for (int c = 0; c < 3; ++c) {
        sum[c] += w * p[c];
        mean[c] += p[c];
      }
      wsum += w;
      ++count;
    }
    float* o = out_rgb + 3 * k;
    if (wsum > 0) {
      for (int c = 0; c < 3; ++c) o[c] = static_cast<float>(sum[c] / wsum);
    } else if (count > 0) {
      for (int c = 0; c < 3; ++c) o[c] = static_cast<float>(mean[c] / count);
    } else {
      o[0] = o[1] = o[2] = 0.0f;
    }
    if (out_alpha != nullptr) out_alpha[k] = count > 0 ? 1.0f : 0.0f;
  }
}

}  // namespace soffit
