// TileGridTracker: the bookkeeping of a tile sink (io/pyramid_sink.h) whose own output tiles
// (TIFF tiles, Deep Zoom tiles with overlap) do not match the builder's tile grid.
//
// The builder announces grid tiles (LevelReader::tile_size(), the same grid at every level)
// in any order. An output tile may need several grid tiles (a 512-pixel TIFF tile needs four
// 256-pixel grid tiles; a 254-pixel Deep Zoom tile with overlap 1 straddles up to four), and a
// grid tile feeds several output tiles. The tracker counts both ways:
//   - GridTileReady() returns the output tiles whose last grid tile this was: they can be
//     read and encoded now;
//   - OutputTileRead() is called once an output tile's pixels have been read, and calls
//     `release` for each grid tile no other output tile still needs, so the sink can hand it
//     back (LevelReader::Release) at once, while it encodes.
// A grid tile that no output tile covers (a level the sink does not store) is reported by
// GridTileReady() as unused, to be released at once.
//
// Output tiles: output level `o` shows pyramid level `level`; its tile (col, row) covers
// [col*ts - overlap, (col+1)*ts + overlap) x (likewise), clipped to the level, as Deep Zoom
// counts (TIFF is overlap 0). Several output levels may show one pyramid level.
//
// Thread safety: AddOutput and GridTileReady from one thread at a time (the sink's caller);
// OutputTileRead from any number of threads at once. Memory: 4 bytes per grid tile and per
// output tile, 1 byte per grid tile for the duplicate check.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "io/status.h"

namespace soffit {

struct OutputTile {
  int output = 0;  // the id AddOutput returned
  int64_t col = 0;
  int64_t row = 0;
};

class TileGridTracker {
 public:
  // `grid`: the reader's tile size (> 0). `level_sizes`: width and height of every pyramid
  // level, level 0 first.
  TileGridTracker(int grid, const std::vector<std::pair<int64_t, int64_t>>& level_sizes);

  // Output level showing pyramid `level` in tiles of `tile_size` with `overlap`; returns its
  // id (0, 1, ... in call order). All outputs are added before the first GridTileReady.
  int AddOutput(int level, int tile_size, int overlap);

  // Grid tile (tx, ty) of `level` is final: appends the output tiles it completes to
  // `ready` and sets `*unused` when no output covers it. A tile outside the level or reported
  // twice is an Internal error naming `who`.
  Status GridTileReady(const std::string& who, int level, int64_t tx, int64_t ty,
                       std::vector<OutputTile>* ready, bool* unused);

  // The pixels of output tile (col, row) of `output` are read: calls release(level, gx, gy)
  // for every grid tile whose last reader this was. Once per output tile.
  template <typename Release>
  void OutputTileRead(const OutputTile& tile, Release&& release) {
    const Output& o = outputs_[static_cast<size_t>(tile.output)];
    GridLevel& g = grid_levels_[static_cast<size_t>(o.level)];
    const Span s = Cover(o, tile.col, tile.row);
    for (int64_t gy = s.y0; gy <= s.y1; ++gy) {
      for (int64_t gx = s.x0; gx <= s.x1; ++gx) {
        if (g.refs[gy * g.tiles_x + gx].fetch_sub(1, std::memory_order_acq_rel) == 1) {
          release(o.level, gx, gy);
        }
      }
    }
  }

  // The same, for an output tile that copied some of its grid tiles' pixels earlier (a
  // Deep Zoom tile's staged parts): `skip(gx, gy)` is true for the grid tiles it already let
  // go of through DropGridTile.
  template <typename Release, typename Skip>
  void OutputTileRead(const OutputTile& tile, Release&& release, Skip&& skip) {
    const Output& o = outputs_[static_cast<size_t>(tile.output)];
    GridLevel& g = grid_levels_[static_cast<size_t>(o.level)];
    const Span s = Cover(o, tile.col, tile.row);
    for (int64_t gy = s.y0; gy <= s.y1; ++gy) {
      for (int64_t gx = s.x0; gx <= s.x1; ++gx) {
        if (skip(gx, gy)) continue;
        if (g.refs[gy * g.tiles_x + gx].fetch_sub(1, std::memory_order_acq_rel) == 1) {
          release(o.level, gx, gy);
        }
      }
    }
  }

  // Output tile `tile`, not yet complete, will not read grid tile (gx, gy) after all (it
  // copied its part): drops that one reference, calling release(level, gx, gy) if it was
  // the last. At most once per pair, and the later OutputTileRead must skip (gx, gy).
  template <typename Release>
  void DropGridTile(const OutputTile& tile, int64_t gx, int64_t gy, Release&& release) {
    const Output& o = outputs_[static_cast<size_t>(tile.output)];
    GridLevel& g = grid_levels_[static_cast<size_t>(o.level)];
    if (g.refs[gy * g.tiles_x + gx].fetch_sub(1, std::memory_order_acq_rel) == 1) {
      release(o.level, gx, gy);
    }
  }

  // Appends to `waiting` the output tiles over grid tile (tx, ty) of `level` that still
  // wait for some other grid tile. Same thread as GridTileReady.
  void WaitingOutputs(int level, int64_t tx, int64_t ty, std::vector<OutputTile>* waiting) const;

  // Output tiles not yet completed by GridTileReady, over every output.
  int64_t outstanding() const { return outstanding_; }
  int64_t cols(int output) const { return outputs_[static_cast<size_t>(output)].cols; }
  int64_t rows(int output) const { return outputs_[static_cast<size_t>(output)].rows; }

 private:
  struct GridLevel {
    int64_t width = 0;
    int64_t height = 0;
    int64_t tiles_x = 0;
    int64_t tiles_y = 0;
    std::unique_ptr<std::atomic<int32_t>[]> refs;  // output tiles that still need the tile
    std::vector<uint8_t> seen;
    std::vector<int> outputs;  // ids showing this level
  };
  struct Output {
    int level = 0;
    int64_t tile_size = 0;
    int64_t overlap = 0;
    int64_t cols = 0;
    int64_t rows = 0;
    std::vector<int32_t> need;  // grid tiles not yet ready, per output tile
  };
  struct Span {  // inclusive ranges
    int64_t x0, x1, y0, y1;
  };

  // The grid tiles output tile (col, row) covers.
  Span Cover(const Output& o, int64_t col, int64_t row) const;
  // The output tiles of `o` that grid tile (tx, ty) of its level feeds.
  Span OutputsOver(const Output& o, int64_t tx, int64_t ty) const;

  int64_t grid_;
  std::vector<GridLevel> grid_levels_;
  std::vector<Output> outputs_;
  int64_t outstanding_ = 0;
};

}  // namespace soffit
