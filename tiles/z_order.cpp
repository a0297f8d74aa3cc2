#include "tiles/z_order.h"

#include <algorithm>

namespace soffit {
namespace {

// The even bits of `code`, packed: one coordinate of a Morton code.
int64_t Compact(uint64_t code) {
  uint64_t v = code & 0x5555555555555555ull;
  v = (v | (v >> 1)) & 0x3333333333333333ull;
  v = (v | (v >> 2)) & 0x0F0F0F0F0F0F0F0Full;
  v = (v | (v >> 4)) & 0x00FF00FF00FF00FFull;
  v = (v | (v >> 8)) & 0x0000FFFF0000FFFFull;
  v = (v | (v >> 16)) & 0x00000000FFFFFFFFull;
  return static_cast<int64_t>(v);
}

}  // namespace

ZOrder::ZOrder(int64_t tiles_x, int64_t tiles_y) : tiles_x_(tiles_x), tiles_y_(tiles_y) {
  while (side_ < std::min(tiles_x, tiles_y)) side_ *= 2;
  blocks_x_ = std::max<int64_t>(1, (tiles_x + side_ - 1) / side_);
}

int64_t ZOrder::Next() {
  while (true) {
    const int64_t bx = block_ % blocks_x_, by = block_ / blocks_x_;
    const int64_t tx = bx * side_ + Compact(code_), ty = by * side_ + Compact(code_ >> 1);
    if (++code_ == static_cast<uint64_t>(side_ * side_)) {
      code_ = 0;
      ++block_;
    }
    if (tx < tiles_x_ && ty < tiles_y_) return ty * tiles_x_ + tx;
  }
}

}  // namespace soffit
