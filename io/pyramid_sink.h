// The contract between the pyramid builder (tiles/pyramid_builder.h) and the output writers
// (TIFF pyramid, Deep Zoom): one pyramid pass feeds every writer.
//
// Levels are numbered as in TIFF: level 0 is full resolution and level k+1 is the 2x2
// reduction of level k, of size ceil(w_k / 2) x ceil(h_k / 2), down to 1x1 (so the level
// count is the one OpenSeadragon computes, and each writer uses the levels it needs; Deep
// Zoom numbers them the other way round).
//
// A sink hears what is final in one of two ways, its choice (wants_tiles()):
//   - by rows (the default): RowsReady(level, rows) says rows [0, rows) of the level are
//     final. Simple, but only a whole-width row can be final, so the builder's working set
//     grows with the canvas width.
//   - by tiles: TileReady(level, tx, ty) says tile (tx, ty) of the builder's tile grid
//     (LevelReader::tile_size(); the same grid, in its own pixels, at every level) is final.
//     The producer may then work in any order (soffit pyramid uses a Z order) and the
//     working set does not depend on the canvas width. The writers in io/ use this.
//
// Call order, from one thread at a time (the builder serialises calls into a sink; a sink may
// use threads of its own inside a call):
//   Begin(info) once; then RowsReady(level, rows) (row sinks) or TileReady(level, tx, ty)
//   (tile sinks) any number of times, for every level, interleaved across levels; then
//   Finish() once. Rows: `rows` strictly increasing per level, the last call for each level
//   having rows == that level's height, and a row of level k+1 announced only after the two
//   rows of level k beneath it. Tiles: every tile of every level exactly once, a tile of
//   level k+1 only after its (up to four) children. After a failed call the builder calls
//   nothing but the destructor, which must discard partial output.
// Memory: a sink holds no level in memory; it reads the rectangles it needs through the
// LevelReader, which stays valid from Begin() until Finish() returns. What has been announced
// stays readable until the sink says it will read it no more, and the builder frees it (in
// memory and on scratch disk) once every sink and the reduction to the next level are done
// with it. A row sink says so through RowsConsumed(); a tile sink calls
// LevelReader::Release(level, tx, ty) exactly once for each tile announced to it. A sink that
// never reports keeps every level readable until Finish(), at the cost of spilling them.
#pragma once

#include <cstdint>
#include <string>

#include "io/status.h"

namespace soffit {

enum class SampleType { kUint8, kUint16, kFloat32 };

constexpr int BytesPerSample(SampleType t) {
  return t == SampleType::kUint8 ? 1 : t == SampleType::kUint16 ? 2 : 4;
}

struct PyramidInfo {
  int64_t width = 0;   // level 0
  int64_t height = 0;
  int channels = 3;    // 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA; alpha 0 means "no data"
  SampleType sample = SampleType::kUint8;
  double mm_per_pixel = 0;  // of level 0; 0 when unknown (no resolution tags written)

  int64_t bytes_per_pixel() const { return channels * BytesPerSample(sample); }
  int level_count() const;  // levels down to and including 1x1
  int64_t level_width(int level) const;
  int64_t level_height(int level) const;
};

class LevelReader {
 public:
  virtual ~LevelReader() = default;
  // Copies [x, x+w) x [y, y+h) of `level` into `out`: rows of w pixels, channels interleaved,
  // no padding. The rectangle must lie inside the level, inside what was announced, and not
  // in a tile that every sink released.
  // Thread safe: a sink may read from several threads at once.
  virtual Status Read(int level, int64_t x, int64_t y, int64_t w, int64_t h, void* out) const = 0;
  // The side of the square tiles TileReady() counts in (0 when the reader has no tile grid).
  // Tile (tx, ty) of a level covers [tx*ts, (tx+1)*ts) x [ty*ts, (ty+1)*ts) of it, clipped.
  virtual int tile_size() const { return 0; }
  // A tile sink will read tile (tx, ty) of `level` no more (see "Memory"). Thread safe, cheap;
  // const because it changes only the reader's bookkeeping, never what a read returns.
  virtual void Release(int level, int64_t tx, int64_t ty) const {}
};

class PyramidSink {
 public:
  virtual ~PyramidSink() = default;
  virtual Status Begin(const PyramidInfo& info, const LevelReader& reader) = 0;
  // How many levels, from level 0, this sink reads for `info` (called before Begin, from the
  // sink's options alone). The builder makes only the most that any of its sinks reads (a flat
  // TIFF needs no reductions), so a sink may still hear of levels past its own.
  virtual int levels_read(const PyramidInfo& info) const { return info.level_count(); }
  // True: the builder calls TileReady, never RowsReady.
  virtual bool wants_tiles() const { return false; }
  // Row sinks: rows [0, rows) of `level` are final.
  virtual Status RowsReady(int level, int64_t rows) {
    return Status::Internal(name() + ": RowsReady() on a sink that takes tiles");
  }
  // Tile sinks: tile (tx, ty) of `level`, in the reader's tile grid, is final.
  virtual Status TileReady(int level, int64_t tx, int64_t ty) {
    return Status::Internal(name() + ": TileReady() on a sink that takes rows");
  }
  // Every level is complete: write what remains and move the output under its final name.
  virtual Status Finish() = 0;
  // Rows [0, r) of `level` that this sink will never read again. Monotonic per level, cheap,
  // callable from any thread at any time between Begin() and Finish().
  virtual int64_t RowsConsumed(int level) const { return 0; }
  // True when RowsConsumed() (row sinks) or Release() calls (tile sinks) report real
  // progress, so a producer may wait on it.
  virtual bool reports_consumption() const { return false; }
  // Tile sinks: announced work not done yet, in the sink's own output tiles (for the
  // producer's back-pressure, PyramidBuilder::WaitForTileSinks). Thread safe, cheap.
  virtual int64_t backlog() const { return 0; }
  // For progress and logs, e.g. "out.tif".
  virtual std::string name() const = 0;
};

}  // namespace soffit
