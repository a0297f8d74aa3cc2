// TiffRowReader: a stripped TIFF's rows, top to bottom, straight into the caller's memory.
//
// Why: a caller that reads every row of a file once (soffit blend reads each layer in one
// pass, then in bands as its tiles move down the canvas) gains nothing from the ImageCache
// and pays for it: OpenImageIO decodes each band into a tile of its own, converts it and
// copies it again, allocating as it goes. Here libtiff reads each row into the caller's
// buffer, no allocation per read; and where the strips are stored as they are read
// (uncompressed, in this machine's byte order for 16 bits) the rows are read from the file
// straight into the caller's buffer with pread, in one call per run of rows that follow one
// another in the file: one copy, out of the page cache, not two (libtiff reads a strip into a
// buffer of its own and copies each scanline out of it; on bench/blend's sets that second copy
// of every layer, twice, was 4% of a blend's CPU).
//
// Samples as stored (interleaved, the file's own type, alpha untouched, as ImageReader with
// its `unassociatedalpha`). Only what nona writes and libtiff reads by scanline: stripped (not
// tiled), contiguous planar configuration, 8 or 16 bits; Open() refuses anything else with a
// Status naming the file, and a caller then reads through ImageReader.
// Rows go forward only for compressed files: Read() of a row before the last one read reopens
// the file and decodes from the top (correct, slow; compressed strips cannot be entered in the
// middle). Uncompressed files are read at any row at the same cost.
// Thread safety: one reader, one thread; readers of the same file may run in parallel.
// Memory: libtiff's strip buffer, and one row of the reader's own for compressed files.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "io/status.h"

namespace soffit {

class TiffRowReader {
 public:
  static Result<std::unique_ptr<TiffRowReader>> Open(const std::filesystem::path& file);
  ~TiffRowReader();
  TiffRowReader(const TiffRowReader&) = delete;
  TiffRowReader& operator=(const TiffRowReader&) = delete;

  int64_t width() const { return width_; }
  int64_t height() const { return height_; }
  int64_t row_bytes() const { return row_bytes_; }  // samples per pixel x bytes per sample x width

  // Rows [y, y + rows) to `out`, `stride` bytes apart (0: row_bytes()).
  Status Read(int64_t y, int64_t rows, uint8_t* out, int64_t stride = 0);
  // Columns [x0, x0 + width) of those rows, `stride` bytes apart (0: packed). Uncompressed,
  // only those bytes are read (one pread per row unless the columns are the whole row);
  // compressed, each scanline is decoded whole into a row buffer of the reader's and the
  // columns copied out of it.
  Status ReadColumns(int64_t y, int64_t rows, int64_t x0, int64_t width, uint8_t* out,
                     int64_t stride = 0);

 private:
  TiffRowReader() = default;
  Status Reopen();
  // The uncompressed path's strips, where Open() found the rows stored as they are read
  // (`bits_per_sample` as Open() read it).
  void FindRawStrips(int bits_per_sample);
  Status ReadRaw(int64_t y, int64_t rows, int64_t x0, int64_t width, uint8_t* out,
                 int64_t stride) const;
  std::filesystem::path file_;
  struct Handle;
  std::unique_ptr<Handle> tif_;
  int64_t width_ = 0, height_ = 0, row_bytes_ = 0;
  int64_t next_row_ = 0;
  int raw_fd_ = -1;  // open for the uncompressed path, else -1
  int64_t rows_per_strip_ = 0;
  std::vector<int64_t> strip_offsets_;
  std::vector<uint8_t> row_;  // one scanline: rows skipped, and reads of part of the columns
};

}  // namespace soffit
