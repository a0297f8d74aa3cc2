#include "engine/render/reference_blend.h"

#include "engine/check.h"

namespace soffit {

ReferenceBlender::ReferenceBlender(int bands) : bands_(bands) {
  SOFFIT_CHECK(bands >= 0 && bands <= 10, "bands must be in [0, 10], got " << bands);
}

void ReferenceBlend(int bands, int64_t origin_x, int64_t origin_y, int width, int height,
                    const std::vector<BlendLayer>& layers, float* out_rgb, float* out_alpha,
                    BlendRect out) {
  SOFFIT_CHECK(bands >= 0 && bands <= 10, "bands must be in [0, 10], got " << bands);
  const int64_t m = int64_t{1} << bands;
  SOFFIT_CHECK(origin_x % m == 0 && origin_y % m == 0, "blend region origin ("
                                                           << origin_x << ", " << origin_y
                                                           << ") is not a multiple of 2^" << bands);
  SOFFIT_CHECK(width >= 0 && height >= 0, "negative region size");
  if (out.width < 0) out = BlendRect{0, 0, width, height};
  SOFFIT_CHECK(out.x >= 0 && out.y >= 0 && out.x + out.width <= width &&
                   out.y + out.height <= height,
               "output rectangle outside the blend region");
  for (const BlendLayer& l : layers) {
    SOFFIT_CHECK(l.complete(), "a blend layer lacks rgb, weight (or owner) or valid");
  }
  for (int64_t j = 0; j < int64_t{out.width} * out.height; ++j) {
    const int64_t k = (out.y + j / out.width) * width + out.x + j % out.width;
    double sum[3] = {0, 0, 0}, wsum = 0, mean[3] = {0, 0, 0};
    int count = 0;
    for (const BlendLayer& l : layers) {
      if (l.valid[k] == 0) continue;
      const float* p = l.rgb + 3 * k;
      const double w = l.WeightAt(k);
      for (int c = 0; c < 3; ++c) {
        sum[c] += w * p[c];
        mean[c] += p[c];
      }
      wsum += w;
      ++count;
    }
    float* o = out_rgb + 3 * j;
    if (wsum > 0) {
      for (int c = 0; c < 3; ++c) o[c] = static_cast<float>(sum[c] / wsum);
    } else if (count > 0) {
      for (int c = 0; c < 3; ++c) o[c] = static_cast<float>(mean[c] / count);
    } else {
      o[0] = o[1] = o[2] = 0.0f;
    }
    if (out_alpha != nullptr) out_alpha[j] = count > 0 ? 1.0f : 0.0f;
  }
}

}  // namespace soffit
