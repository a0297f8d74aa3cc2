// DziWriter: a PyramidSink that writes a Deep Zoom image (the layout OpenSeadragon, and
// Microsoft's Deep Zoom before it, reads).
//
// Output, for a path "DIR/NAME.dzi":
//   DIR/NAME.dzi                     the descriptor (DeepZoom 2008 schema: Format, Overlap,
//                                    TileSize, Size Width/Height), written last;
//   DIR/NAME_files/LEVEL/COL_ROW.EXT one tile per file, EXT = Format ("jpeg" or "png").
// Levels and tiles exactly as OpenSeadragon's DziTileSource computes them (DziLayout):
// maxLevel = ceil(log2(max(w, h))) (in double precision, as JavaScript does it), level L is
// ceil(w / 2^(maxLevel - L)) x ceil(h / 2^(maxLevel - L)), level maxLevel is the full image
// (pyramid level 0), level 0 is 1x1. Tile (c, r) of a level covers
// [c*ts - (c > 0 ? ov : 0), min(level_w, (c+1)*ts + ov)) in x, likewise in y.
// Every tile of every level is written, so the viewer never meets a missing file: no-data
// (alpha 0) becomes `background` in JPEG tiles and stays transparent in PNG tiles (PNG keeps
// the alpha channel; JPEG flattens partial alpha onto the background).
//
// Streaming and atomicity: a tile sink (io/pyramid_sink.h). Each tile is read, encoded and
// written on TBB threads in the background as soon as every grid tile it covers (overlap
// included) is announced, in any order (see tile_job_runner.h, tile_grid_tracker.h).
// They go to a temporary folder "NAME_files.tmp-PID-N" next to the final one; Finish()
// removes any previous NAME.dzi, swaps the folder into place (a previous NAME_files is
// removed), then writes NAME.dzi through an AtomicFile, so the descriptor's presence means
// the tiles are complete. A failed or abandoned writer removes its temporary folder.
// Tile files are not fsynced one by one (that would cost more than the encoding); the
// descriptor is.
//
// Contract: the PyramidSink call order (io/pyramid_sink.h), calls from one thread at a time;
// the writer reads the LevelReader from its own threads until Finish() returns. Input:
// 1 to 4 channels of 8-bit samples; 16-bit samples only with PNG tiles (16-bit PNG).
// Memory: about tokens x 2 tile buffers; no level is held. A Deep Zoom tile (254 + 2 px of
// overlap) straddles the builder's grid tiles (256 px), so it needs grid tiles that a Z-order
// producer finishes far apart in time: at the seams between large Z blocks, a row and a
// column of grid tiles stay resident (about 80 MiB at 32768^2 RGB) although the tiles still
// waiting need only the parts under them. With max_staged_bytes > 0 the writer copies those
// parts out of a grid tile that has waited `stage_after` announcements and releases it, so
// a seam holds about a third of the pixels (measured, docs/pyramid-outputs.md). The copies
// are the writer's own memory, at most max_staged_bytes (past it, grid tiles stay held as
// without staging); peak_staged_bytes() reports the most held at once. Staging changes no
// output byte. A producer that can compute the first levels again from its input
// (SetSourceReader; soffit pyramid: levels 0 and 1) lets the writer drop the copies of their
// parts that have waited `source_after` announcements (or make none, past the cap): it
// computes them again when their Deep Zoom tile completes, trading a second decode of the
// far seam tiles for their memory, so what the seams hold no longer grows with the canvas
// width but for the levels above (a sixteenth of the pixels from level 2 up).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "io/pyramid_sink.h"
#include "io/status.h"

namespace soffit {

struct DziOptions {
  enum class Format { kJpeg, kPng };

  int tile_size = 254;  // OpenSeadragon's and vips' default; 1..8192
  int overlap = 1;      // pixels shared with each neighbouring tile; 0..tile_size/2
  Format format = Format::kJpeg;
  int jpeg_quality = 85;    // 1..100
  int png_compression = 6;  // zlib level 0..9
  // What no-data becomes in JPEG tiles (grey images use background[0]).
  std::array<uint8_t, 3> background = {0, 0, 0};
  // Tiles in flight in the encoding pipeline; 0 means twice TBB's default concurrency.
  int tokens = 0;
  // How many complete tiles may wait for encoding before TileReady() blocks.
  int64_t max_queued_tiles = 4096;
  // Seam staging (see the class comment): a grid tile still held for some Deep Zoom tile
  // `stage_after` announcements after its own has the parts those tiles need copied out,
  // and is released; the copies take at most `max_staged_bytes` (0: no staging).
  int64_t max_staged_bytes = 0;
  int64_t stage_after = 64;
  // With a source (SetSourceReader): a copied part of a level the source computes is freed,
  // to be computed again instead, once its grid tile is `source_after` announcements old, so
  // only the far seams (the ones that grow with the canvas) pay for the second decode.
  int64_t source_after = 256;

  Status Check() const;
  // "jpeg" or "png": the descriptor's Format and the tile files' extension.
  const char* format_name() const { return format == Format::kJpeg ? "jpeg" : "png"; }
};

struct TileRect {
  int64_t x = 0;
  int64_t y = 0;
  int64_t w = 0;
  int64_t h = 0;
};

// Deep Zoom level and tile geometry, as OpenSeadragon's DziTileSource computes it.
class DziLayout {
 public:
  DziLayout(int64_t width, int64_t height, int tile_size, int overlap);

  // ceil(log2(max(width, height))) evaluated as OpenSeadragon does (Math.log ratio in
  // double), so the rare sizes where that differs from the exact value (max side exactly
  // 2^29, 2^31, ...) get the level OpenSeadragon will ask for.
  static int MaxLevel(int64_t width, int64_t height);

  int max_level() const { return max_level_; }
  int level_count() const { return max_level_ + 1; }
  int64_t level_width(int level) const { return levels_[static_cast<size_t>(level)].width; }
  int64_t level_height(int level) const { return levels_[static_cast<size_t>(level)].height; }
  int64_t cols(int level) const;
  int64_t rows(int level) const;
  // Pixels of tile (col, row) of `level`, overlap included, clipped to the level.
  TileRect tile(int level, int64_t col, int64_t row) const;
  // The pyramid level (io/pyramid_sink.h numbering) whose pixels Deep Zoom `level` shows,
  // given the pyramid's level count (more than one Deep Zoom level can map to the 1x1 level
  // in the rare case above).
  int pyramid_level(int level, int pyramid_levels) const;

 private:
  struct Size {
    int64_t width;
    int64_t height;
  };
  int tile_size_;
  int overlap_;
  int max_level_;
  std::vector<Size> levels_;
};

class DziWriter final : public PyramidSink {
 public:
  // `dzi_path` is "DIR/NAME.dzi"; DIR must exist. Nothing touches the disk before Begin().
  explicit DziWriter(std::filesystem::path dzi_path, DziOptions options = {});
  ~DziWriter() override;  // an unfinished writer removes its temporary folder
  DziWriter(const DziWriter&) = delete;
  DziWriter& operator=(const DziWriter&) = delete;

  Status Begin(const PyramidInfo& info, const LevelReader& reader) override;
  bool wants_tiles() const override { return true; }
  Status TileReady(int level, int64_t tx, int64_t ty) override;
  Status Finish() override;
  std::string name() const override;
  // Each grid tile is released as soon as every Deep Zoom tile it feeds has been read.
  bool reports_consumption() const override { return true; }
  // Deep Zoom tiles complete but not yet written.
  int64_t backlog() const override;
  // The most bytes of staged parts held at once (<= DziOptions::max_staged_bytes).
  int64_t peak_staged_bytes() const;

  // Computes [x, x+w) x [y, y+h) of pyramid `level` (rows of w pixels, packed) from the
  // producer's own input; the rectangle always lies inside one of the reader's grid tiles.
  using SourceReader = std::function<Status(int level, int64_t x, int64_t y, int64_t w,
                                            int64_t h, void* out)>;
  // Optional, before Begin(): with staging on, parts of pyramid levels below `levels` are
  // read again through `source` instead of being copied. It must return exactly the pixels
  // the LevelReader holds, and be callable from many threads at once.
  void SetSourceReader(SourceReader source, int levels);

  // "DIR/NAME_files" for "DIR/NAME.dzi".
  static std::filesystem::path TilesFolder(const std::filesystem::path& dzi_path);
  // The descriptor's text.
  static std::string Descriptor(int64_t width, int64_t height, const DziOptions& options);

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace soffit
