// ZOrder: the tiles of a grid in Z (Morton) order, for producers that feed the pyramid
// builder (tiles/pyramid_builder.h) tile by tile.
//
// In Z order each 2x2 group of tiles, and each 2x2 group of those up the pyramid, is finished
// together, so the builder reduces it at once: a tile waits for at most three siblings per
// level, and with tile sinks the working set does not grow with the canvas
// (docs/tile-cache.md, "Readiness per tile"). A grid that is not square is cut into square
// blocks whose side is the smallest power of two at least the grid's shorter side, visited
// in raster order, so a thin strip is not walked as a huge, mostly empty square.
//
// Thread safety: none (one producer's serial stage calls Next()). Memory: a few words.
#pragma once

#include <cstdint>

namespace soffit {

class ZOrder {
 public:
  ZOrder(int64_t tiles_x, int64_t tiles_y);
  // The next tile as an index ty * tiles_x + tx. Call it tiles_x * tiles_y times; every
  // tile comes exactly once.
  int64_t Next();
  // The side of the square blocks (a power of two).
  int64_t block_side() const { return side_; }

 private:
  int64_t tiles_x_, tiles_y_;
  int64_t side_ = 1;
  int64_t blocks_x_ = 1;
  int64_t block_ = 0;
  uint64_t code_ = 0;
};

}  // namespace soffit
