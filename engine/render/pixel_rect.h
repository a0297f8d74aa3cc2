// A rectangle of canvas pixels, the unit every render stage works on: columns [x, x + width),
// rows [y, y + height), pixel centres at integers (io/canvas.h). A rectangle may reach past
// the canvas (a tile's halo does); stages treat pixels there like any other.
//
// Thread safety: a plain value.
#pragma once

#include <algorithm>
#include <cstdint>

namespace soffit {

struct PixelRect {
  int64_t x = 0;
  int64_t y = 0;
  int64_t width = 0;
  int64_t height = 0;

  int64_t x_end() const { return x + width; }
  int64_t y_end() const { return y + height; }
  int64_t pixel_count() const { return width * height; }
  bool empty() const { return width <= 0 || height <= 0; }

  // This rectangle grown by `m` pixels on every side.
  PixelRect Grown(int64_t m) const { return {x - m, y - m, width + 2 * m, height + 2 * m}; }
  // The smallest rectangle containing this one whose origin is a multiple of `multiple`
  // (> 0) in both axes, for stages whose grids are anchored to absolute canvas coordinates.
  PixelRect WithAlignedOrigin(int64_t multiple) const {
    const auto floor_to = [multiple](int64_t v) {
      const int64_t q = v >= 0 ? v / multiple : -((-v + multiple - 1) / multiple);
      return q * multiple;
    };
    const int64_t ax = floor_to(x), ay = floor_to(y);
    return {ax, ay, x_end() - ax, y_end() - ay};
  }
  PixelRect Intersection(const PixelRect& o) const {
    const int64_t x0 = std::max(x, o.x), y0 = std::max(y, o.y);
    const int64_t x1 = std::min(x_end(), o.x_end()), y1 = std::min(y_end(), o.y_end());
    return {x0, y0, std::max<int64_t>(0, x1 - x0), std::max<int64_t>(0, y1 - y0)};
  }
};

}  // namespace soffit
