#include "engine/render/srgb_transfer.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace soffit {

double SrgbDecode(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
}

double SrgbEncode(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1 / 2.4) - 0.055;
}

const float* SrgbToLinear16Table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (int i = 0; i < 65536; ++i) t[i] = static_cast<float>(SrgbDecode(i / 65535.0));
    return t;
  }();
  return table.data();
}

uint8_t LinearToSrgb8(float linear) {
  constexpr int kSize = 65536;
  static const std::vector<uint8_t> table = [] {
    std::vector<uint8_t> t(kSize + 1);
    for (int i = 0; i <= kSize; ++i) {
      t[i] = static_cast<uint8_t>(std::lround(255.0 * SrgbEncode(static_cast<double>(i) / kSize)));
    }
    return t;
  }();
  // NaN compares false both ways and lands on 0, like black.
  const float x = linear > 0.0f ? (linear < 1.0f ? linear : 1.0f) : 0.0f;
  return table[static_cast<int>(x * kSize + 0.5f)];
}

}  // namespace soffit
