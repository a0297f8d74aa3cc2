#include "io/pyramid_sink.h"

#include <algorithm>

namespace soffit {

int64_t PyramidInfo::level_width(int level) const {
  int64_t w = width;
  for (int i = 0; i < level; ++i) w = (w + 1) / 2;
  return w;
}

int64_t PyramidInfo::level_height(int level) const {
  int64_t h = height;
  for (int i = 0; i < level; ++i) h = (h + 1) / 2;
  return h;
}

int PyramidInfo::level_count() const {
  // OpenSeadragon: maxLevel = ceil(log2(max(w, h))), levels 0..maxLevel. Counting ceil-halvings
  // down to 1 gives the same number without floating point.
  int64_t m = std::max(width, height);
  int count = 1;
  while (m > 1) {
    m = (m + 1) / 2;
    ++count;
  }
  return count;
}

}  // namespace soffit
