// The contract between the pyramid builder (tiles/pyramid_builder.h) and the output writers
// (TIFF pyramid, Deep Zoom): one pyramid pass feeds every writer.
//
// Levels are numbered as in TIFF: level 0 is full resolution and level k+1 is the 2x2
// reduction of level k, of size ceil(w_k / 2) x ceil(h_k / 2), down to 1x1 (so the level
// count is the one OpenSeadragon computes, and each writer uses the levels it needs; Deep
// Zoom numbers them the other way round).
//
// Call order, from one thread at a time (the builder serialises calls into a sink; a sink may
// use threads of its own inside a call):
//   Begin(info) once; then RowsReady(level, rows) any number of times, for every level,
//   interleaved across levels, with `rows` strictly increasing per level and the last call for
//   each level having rows == that level's height; then Finish() once. After a failed call
//   the builder calls nothing but the destructor, which must discard partial output.
// Memory: a sink holds no level in memory; it reads the rectangles it needs through the
// LevelReader, which stays valid from Begin() until Finish() returns. A rectangle whose rows
// have been announced stays readable until the sink reports, through RowsConsumed(), that it
// will read those rows no more; the builder then frees them (in memory and on scratch disk)
// once every sink and the reduction to the next level are done with them. A sink that never
// reports keeps every level readable until Finish(), at the cost of spilling them.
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
  // no padding. The rectangle must lie inside the level and inside its announced rows.
  // Thread safe: a sink may read from several threads at once.
  virtual Status Read(int level, int64_t x, int64_t y, int64_t w, int64_t h, void* out) const = 0;
};

class PyramidSink {
 public:
  virtual ~PyramidSink() = default;
  virtual Status Begin(const PyramidInfo& info, const LevelReader& reader) = 0;
  // Rows [0, rows) of `level` are final.
  virtual Status RowsReady(int level, int64_t rows) = 0;
  // Every level is complete: write what remains and move the output under its final name.
  virtual Status Finish() = 0;
  // Rows [0, r) of `level` that this sink will never read again. Monotonic per level, cheap,
  // callable from any thread at any time between Begin() and Finish().
  virtual int64_t RowsConsumed(int level) const { return 0; }
  // True when RowsConsumed() reports real progress, so a producer may wait on it.
  virtual bool reports_consumption() const { return false; }
  // For progress and logs, e.g. "out.tif".
  virtual std::string name() const = 0;
};

}  // namespace soffit
