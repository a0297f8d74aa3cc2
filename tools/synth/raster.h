// Small in-memory pixel buffers for the synthetic survey's library calls (a rendered image,
// a canvas rectangle of true texture or crack mask). Interleaved channels, rows top to bottom.
//
// These hold one rectangle that the caller asked for; nothing in soffit synth holds a whole
// survey or a whole canvas. Ownership: a plain value owning its pixels.
#pragma once

#include <cstdint>
#include <vector>

namespace soffit {

// A rectangle of canvas pixels: columns [x0, x0 + width), rows [y0, y0 + height).
struct CanvasRect {
  int64_t x0 = 0;
  int64_t y0 = 0;
  int width = 0;
  int height = 0;
};

template <typename T>
struct Raster {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<T> pixels;

  Raster() = default;
  Raster(int w, int h, int c) : width(w), height(h), channels(c), pixels(size_t(w) * h * c) {}
  T& at(int x, int y, int c = 0) { return pixels[(size_t(y) * width + x) * channels + c]; }
  const T& at(int x, int y, int c = 0) const {
    return pixels[(size_t(y) * width + x) * channels + c];
  }
  T* row(int y) { return pixels.data() + size_t(y) * width * channels; }
  const T* row(int y) const { return pixels.data() + size_t(y) * width * channels; }
};

using Raster8 = Raster<uint8_t>;
using RasterF = Raster<float>;

}  // namespace soffit
