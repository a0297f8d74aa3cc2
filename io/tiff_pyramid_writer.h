// TiffPyramidWriter: a PyramidSink that writes a tiled, pyramidal (Big)TIFF with libtiff.
//
// Output: level 0 and its reductions, down to and including the first level that fits in one
// tile, as tiled directories of the same tile size. Two layouts:
//   - kChain (default): every level is a top-level IFD; reduced levels carry
//     NewSubfileType = FILETYPE_REDUCEDIMAGE. GDAL lists them as overviews, OpenSlide's
//     generic-tiff reader and vips (page=N) as levels.
//   - kSubIfd: level 0 is the only top-level IFD and the reduced levels are its SubIFDs (also
//     FILETYPE_REDUCEDIMAGE), as OME-TIFF, Bio-Formats / QuPath and tifffile read pyramids;
//     level 0 then carries a minimal OME-XML ImageDescription (option `ome_xml`).
// Compression: JPEG (default, quality 85; RGB as YCbCr 4:2:0, grey as grey; 8-bit only),
// deflate or zstd (horizontal predictor for integer samples), or none. Alpha (2 or 4
// channels) is kept as an unassociated ExtraSample for lossless compressions; JPEG has no
// alpha, so it is flattened onto `background` (no-data becomes the background colour).
// Resolution: with mm_per_pixel > 0, ResolutionUnit = centimetre and X/YResolution =
// 10 / mm_per_pixel pixels per cm at level 0, halved at each level.
// BigTIFF: kAuto switches to BigTIFF when a conservative size estimate (EstimateBytes) could
// pass 4 GiB; kAlways / kNever force it.
//
// How it streams: a tile sink (io/pyramid_sink.h). Each TIFF tile is encoded on TBB threads
// in the background as soon as the grid tiles it covers are announced (TileReady returns at
// once, see tile_job_runner.h and tile_grid_tracker.h), in whatever order they come, so
// encoding overlaps the pyramid computation and the producer's order is free. Level 0's
// tiles go straight into the output file in a fixed order (row by row, or stripe by stripe:
// `level0_stripe`; one that completes before its turn waits in the spool, so the bytes never
// depend on the completion order); the reduced levels,
// produced interleaved with level 0, go to an unlinked spool file of compressed tiles next to
// the output. Finish() writes level 0's directory and then copies
// each reduced level's compressed tiles into its own directory (TIFFWriteRawTile), so no
// tile is ever encoded or decoded twice. Everything is written under a temporary name
// (AtomicFile) and renamed at the end of Finish(); a failed or abandoned writer removes it.
// The file's pages are handed to the disk as they are written (io/fd_io.h, WriteBehind), so
// the fsync before the rename waits for the last few megabytes, not the whole file.
//
// Contract: the PyramidSink call order (io/pyramid_sink.h). Calls come from one thread at a
// time; the writer runs threads of its own, and reads the LevelReader from them (until
// Finish() returns). Errors from the reader, the encoder or the disk are reported by the
// TileReady() or Finish() call that follows them.
// Memory: about tokens x 2 tiles of buffers, plus 12-16 bytes of index and 8 bytes of
// bookkeeping per tile; no level is ever held. Disk: the spool holds the reduced levels'
// compressed tiles (about a third of the output) until Finish(), plus the level-0 tiles that
// came early (up to the rest of the output with a Z-order producer).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "io/pyramid_sink.h"
#include "io/status.h"
#include "io/tiff_tile_encoder.h"

namespace soffit {

struct TiffPyramidOptions {
  enum class Layout { kChain, kSubIfd };
  enum class BigTiff { kAuto, kAlways, kNever };

  Layout layout = Layout::kChain;
  TiffCompression compression = TiffCompression::kJpeg;
  int tile_size = 256;    // 256 or 512 usual; any multiple of 16 in [16, 4096]
  int jpeg_quality = 85;  // 1..100
  int deflate_level = 6;  // 1..12 (libdeflate's scale; 6 is zlib's default)
  int zstd_level = 9;     // 1..22 (9 as libtiff and GDAL default to)
  bool predictor = true;  // horizontal differencing for deflate/zstd on 8/16-bit samples
  BigTiff bigtiff = BigTiff::kAuto;
  // Colour that no-data (alpha 0) becomes when alpha cannot be stored (JPEG); partially
  // transparent pixels are blended onto it. Grey images use background[0].
  std::array<uint8_t, 3> background = {0, 0, 0};
  bool ome_xml = true;  // kSubIfd only: an OME-XML ImageDescription on level 0
  // Tiles in flight in the encoding pipeline (each costs about two tile buffers); 0 means
  // twice TBB's default concurrency.
  int tokens = 0;
  // How many complete tiles may wait for encoding before TileReady() blocks.
  int64_t max_queued_tiles = 4096;
  // Level 0 only: a flat tiled TIFF (as Enblend writes a flat image), the reductions unread.
  bool flat = false;
  // The order level 0's tiles go into the file in, which a producer sets to the order it
  // makes them in (those that come early wait in the spool, on disk, and are written twice).
  // 0: row by row. N > 0: stripes of N pixels of width, each row by row, left to right (a
  // tile belongs to the stripe of its last column), for a producer that goes down the canvas
  // a stripe at a time. Any order gives the same image; the bytes follow the order.
  int64_t level0_stripe = 0;

  // Checks the fields that do not depend on the image; Begin() checks the rest.
  Status Check() const;
};

class TiffPyramidWriter final : public PyramidSink {
 public:
  // Writes `path` (its folder must exist). Nothing touches the disk before Begin().
  explicit TiffPyramidWriter(std::filesystem::path path, TiffPyramidOptions options = {});
  ~TiffPyramidWriter() override;  // an unfinished writer removes its temporary files
  TiffPyramidWriter(const TiffPyramidWriter&) = delete;
  TiffPyramidWriter& operator=(const TiffPyramidWriter&) = delete;

  Status Begin(const PyramidInfo& info, const LevelReader& reader) override;
  int levels_read(const PyramidInfo& info) const override;  // LevelsToWrite
  bool wants_tiles() const override { return true; }
  Status TileReady(int level, int64_t tx, int64_t ty) override;
  Status Finish() override;
  std::string name() const override;
  // Each grid tile is released as soon as every TIFF tile it feeds has been read; those of
  // levels past the last one written at once.
  bool reports_consumption() const override { return true; }
  // TIFF tiles complete but not yet written (or spooled).
  int64_t backlog() const override;

  // Levels written for this image and tile size: 0..n-1, where n-1 is the first level whose
  // width and height are both <= tile_size (1 with TiffPyramidOptions::flat).
  static int LevelsToWrite(const PyramidInfo& info, int tile_size);
  static int LevelsToWrite(const PyramidInfo& info, const TiffPyramidOptions& options);
  // A bound on the output size, for the BigTIFF decision: uncompressed tile bytes for
  // none/deflate/zstd (plus 1% for incompressible data); for JPEG a fraction of them that
  // bounds JPEG of pure noise (RGB 0.4, grey 0.9 up to quality 90; 0.75 and 1.7 above);
  // plus the directories and tile index.
  static int64_t EstimateBytes(const PyramidInfo& info, const TiffPyramidOptions& options);

  // Valid after Begin().
  bool is_bigtiff() const;
  int levels() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace soffit
