// TiledSummedAreaTable: an integral image (Viola and Jones; the crack-detection paper's
// Section IV) that is itself tiled, so no stage ever holds the whole table.
//
// Over a grid of width x height cells with values v(x, y), the table answers
//   S(X, Y) = sum of v over cells [0, X) x [0, Y)          (0 <= X <= width, 0 <= Y <= height)
// and so the sum over any window [x0, x1) x [y0, y1) as S(x1, y1) - S(x0, y1) - S(x1, y0) +
// S(x0, y0): four lookups. Each lookup reads one tile. A tile of T x T cells at cell origin
// (x0, y0) stores, as doubles:
//   P(i, j)    its local inclusive prefix sums, over local cells [0, i] x [0, j];
//   top(i)     the carried column totals from the tiles above: cells x0..x0+i of all rows < y0;
//   left(j)    the carried row totals from the tiles to the left: rows y0..y0+j of columns < x0;
//   corner     everything above and to the left: cells [0, x0) x [0, y0);
// so S(X, Y) = corner + top(i) + left(j) + P(i, j) with (i, j) the local position of cell
// (X - 1, Y - 1). A tile's carries come from the bottom row of the tile above (top) and the
// right column of the tile to the left (left, corner), which is why Build() goes in raster
// order and only ever needs a tile's upper and left neighbours.
//
// Sums are exact for integer cell values up to 2^53 in total (doubles), so a window's sum does
// not depend on the tile size.
//
// Memory: the tiles live in a TileCache layer (8 (T^2 + 2T + 1) bytes each), within its budget
// and spilled to its store beyond it; Build() pins at most three tiles at a time, a lookup one.
// Thread safety: Build() on one thread; afterwards lookups from any number of threads.
// Ownership: the table owns its cache layer and drops it when destroyed; the cache must
// outlive it.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>

#include "io/status.h"
#include "tiles/tile_cache.h"

namespace soffit {

class TiledSummedAreaTable {
 public:
  // Fills `out` (h rows of w doubles) with the cell values of [x, x + w) x [y, y + h).
  using CellReader = std::function<Status(int64_t x, int64_t y, int w, int h, double* out)>;

  static Result<std::unique_ptr<TiledSummedAreaTable>> Build(TileCache* cache, int64_t width,
                                                             int64_t height, int tile_size,
                                                             const CellReader& cells);
  ~TiledSummedAreaTable();
  TiledSummedAreaTable(const TiledSummedAreaTable&) = delete;
  TiledSummedAreaTable& operator=(const TiledSummedAreaTable&) = delete;

  int64_t width() const { return width_; }
  int64_t height() const { return height_; }
  int tile_size() const { return tile_; }

  // S(X, Y) (see above); X and Y are clamped to [0, width] and [0, height].
  Result<double> PrefixSum(int64_t x, int64_t y) const;
  // The sum over [x0, x1) x [y0, y1) after clipping to the grid (empty: 0).
  Result<double> WindowSum(int64_t x0, int64_t y0, int64_t x1, int64_t y1) const;
  // S at every (xs[i], ys[j]), into out[j * xs.size() + i]; each tile is pinned once per call
  // rather than once per lookup. `xs` and `ys` need not be sorted.
  Status PrefixSums(std::span<const int64_t> xs, std::span<const int64_t> ys, double* out) const;

 private:
  TiledSummedAreaTable(TileCache* cache, uint32_t layer, int64_t width, int64_t height, int tile);
  Status BuildTile(int64_t tx, int64_t ty, const CellReader& cells, std::vector<double>* values);
  TileKey Key(int64_t tx, int64_t ty) const;
  int64_t TileW(int64_t tx) const;
  int64_t TileH(int64_t ty) const;

  TileCache* cache_;
  uint32_t layer_;
  int64_t width_, height_;
  int tile_;
  int64_t tiles_x_, tiles_y_;
};

}  // namespace soffit
