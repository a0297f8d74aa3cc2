// The layers' pixels for `soffit blend` (tools/blend_command.cpp), read row by row in canvas
// order so each row of each layer is decoded once per pass.
//
// LayerRowSource reads one layer's rows in order: straight from its TIFF with libtiff
// (io/tiff_row_reader.h: one copy into the caller's buffer), or through the ImageReader
// (the ImageCache) where libtiff cannot read the file by rows (tiled, separate planes); the
// ImageCache, and so the codec module (io/codecs.h), is opened only for such a file.
// LayerWindows holds, for every layer, a window of its rows that slides down as the blend
// moves down the canvas one row of tiles at a time: rows kept from the band above are moved,
// not read again, and a layer's buffer goes back to a pool once the bands have passed it.
//
// Samples as stored: interleaved, the file's own type (8 or 16 bits), alpha untouched.
// Memory: LayerWindows holds at most `max_rows` rows of every layer meeting the current band
// (PeakBytes() gives the most for a sequence of bands, for memory plans), plus libtiff's
// strip buffer per open layer. Thread safety: Advance() on one thread (it reads layers in
// parallel itself); Row() from any number of threads between Advance() calls.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "io/image_reader.h"
#include "io/status.h"
#include "io/tiff_row_reader.h"

namespace soffit {

struct LayerRowsSpec {
  std::filesystem::path file;
  int64_t x0 = 0, y0 = 0;  // canvas position of its top-left pixel
  int64_t width = 0, height = 0;
  int channels = 4;  // samples per pixel, alpha included
  bool sixteen = false;
  int64_t row_bytes() const { return width * channels * (sixteen ? 2 : 1); }
};

class LayerRowSource {
 public:
  LayerRowSource(const LayerRowsSpec& spec, const ImageReader& reader);
  // Whether libtiff reads the layer by rows (so its source never needs the ImageCache, nor the
  // codec module): for memory plans, before any source is made.
  static bool ReadsDirectly(const LayerRowsSpec& spec);
  // Layer rows [y, y + rows), packed (row_bytes() each), into `out`. Forward reading is the
  // fast case; going back restarts the file.
  Status Read(int64_t y, int64_t rows, uint8_t* out);

 private:
  const LayerRowsSpec& spec_;
  const ImageReader& reader_;
  std::unique_ptr<TiffRowReader> direct_;
  bool opened_ = false;
  bool checked_ = false;  // the ImageCache's view of the file, before its first read
};

class LayerWindows {
 public:
  LayerWindows(const std::vector<LayerRowsSpec>& layers, const ImageReader& reader,
               int64_t max_rows);
  ~LayerWindows();

  // Every layer's window then holds its rows inside canvas rows [y0, y1) (y1 - y0 at most
  // max_rows, bands moving down: y0 never decreases).
  Status Advance(int64_t y0, int64_t y1);
  // Layer k's canvas row `y` (held by its window) from its first pixel.
  const uint8_t* Row(int k, int64_t y) const;
  int64_t bytes() const;       // held now, pool included
  int64_t peak_bytes() const;  // the most bytes() was after an Advance()

  // The most the windows hold over bands [b y0, b y1) of the rows of `bands`: for memory plans.
  static int64_t PeakBytes(const std::vector<LayerRowsSpec>& layers,
                           const std::vector<std::pair<int64_t, int64_t>>& bands);

 private:
  struct Window;
  const std::vector<LayerRowsSpec>& layers_;
  const ImageReader& reader_;
  int64_t max_rows_;
  std::vector<std::unique_ptr<Window>> windows_;
  std::vector<std::vector<uint8_t>> pool_;
  int64_t peak_ = 0;
};

}  // namespace soffit
