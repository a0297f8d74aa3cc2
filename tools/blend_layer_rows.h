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
// The windows may be limited to a stripe of canvas columns (the blend's tiles then go stripe
// by stripe, each top to bottom): a window holds only the layer's columns inside the stripe,
// so what the windows hold depends on the stripe's width, not the canvas's. Each stripe reads
// its layers from their top again (a compressed layer is decoded whole once per stripe it
// meets; an uncompressed one reads only the stripe's bytes).
//
// Samples as stored: interleaved, the file's own type (8 or 16 bits), alpha untouched.
// Memory: LayerWindows holds at most `max_rows` rows of every layer meeting the current band,
// over the stripe's columns (PeakBytes() gives the most for the stripes and bands, for memory
// plans), plus libtiff's strip buffer per open layer and one row per compressed layer read
// in part. Thread safety: Advance() on one thread (it reads layers in
// parallel itself); Pixel() and stride() from any number of threads between Advance() calls.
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
  int64_t pixel_bytes() const { return channels * (sixteen ? 2 : 1); }
  int64_t row_bytes() const { return width * pixel_bytes(); }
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
  // Columns [x0, x0 + width) of those rows, packed.
  Status Read(int64_t y, int64_t rows, int64_t x0, int64_t width, uint8_t* out);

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

  // Every layer's window then holds its pixels inside canvas rows [y0, y1) (y1 - y0 at most
  // max_rows) and canvas columns [x0, x1), the stripe. Within a stripe the bands move down
  // (y0 never decreases); another stripe, or a band above the last, starts the windows again.
  Status Advance(int64_t x0, int64_t x1, int64_t y0, int64_t y1);
  // Layer k's samples of canvas pixel (x, y), which its window holds; the pixels to its right
  // follow it, the next row is stride(k) bytes on.
  const uint8_t* Pixel(int k, int64_t x, int64_t y) const;
  int64_t stride(int k) const;
  int64_t bytes() const;       // held now, pool included
  int64_t peak_bytes() const;  // the most bytes() was after an Advance()

  // The most the windows hold over canvas columns [s x0, s x1) of each of `stripes` and rows
  // [b y0, b y1) of each of `bands`: for memory plans.
  static int64_t PeakBytes(const std::vector<LayerRowsSpec>& layers,
                           const std::vector<std::pair<int64_t, int64_t>>& stripes,
                           const std::vector<std::pair<int64_t, int64_t>>& bands);

 private:
  struct Window;
  const std::vector<LayerRowsSpec>& layers_;
  const ImageReader& reader_;
  int64_t max_rows_;
  std::vector<std::unique_ptr<Window>> windows_;
  std::vector<std::vector<uint8_t>> pool_;
  int64_t x0_ = -1, x1_ = -1, y0_ = 0;  // the stripe, and the last band's top
  int64_t peak_ = 0;
};

}  // namespace soffit
