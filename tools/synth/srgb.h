// The sRGB transfer curve: synthetic images and the true texture are encoded with it, so an
// 8-bit pixel means the same reflectance in both.
//
// Thread safety: pure functions; the lookup table is built once, thread-safely (a function-
// local static).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace soffit {

inline double SrgbFromLinear(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1 / 2.4) - 0.055;
}

inline double LinearFromSrgb(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
}

// Linear [0, 1] to an 8-bit sRGB code through a table fine enough (1/16384 in linear) that
// the darkest codes are still reached one by one.
inline uint8_t EncodeSrgb8(double linear) {
  constexpr int kSize = 16384;
  static const std::array<uint8_t, kSize + 1> table = [] {
    std::array<uint8_t, kSize + 1> t{};
    for (int i = 0; i <= kSize; ++i) {
      t[i] = static_cast<uint8_t>(std::lround(255.0 * SrgbFromLinear(double(i) / kSize)));
    }
    return t;
  }();
  const double x = std::clamp(linear, 0.0, 1.0);
  return table[static_cast<int>(x * kSize + 0.5)];
}

}  // namespace soffit
