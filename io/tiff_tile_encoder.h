// Compresses one whole TIFF tile into the bytes TIFFWriteRawTile stores, outside libtiff.
//
// libtiff encodes on the thread that writes the file; to compress tiles on many threads the
// pyramid writer encodes each tile here and hands libtiff finished bytes. The output is byte
// for byte what libtiff's own codec would accept on reading:
//   - kJpeg: an abbreviated JPEG stream (tables in the JPEGTables tag, see jpeg_codec.h);
//     RGB as YCbCr 4:2:0 (Photometric YCbCr, YCbCrSubsampling 2 2), grey as one component.
//   - kDeflate: a zlib stream (Compression 8, "Adobe deflate"), made with libdeflate.
//   - kZstd: a zstd frame (Compression 50000).
//   - kNone: the samples as they are.
// With the horizontal predictor (TIFF Predictor 2, integer samples only) each row is
// differenced in place before compression, samples in native byte order (the file's order:
// libtiff writes files in the machine's byte order).
//
// Thread safety: one encoder per thread (it owns compressor contexts). Memory: about one tile
// of scratch for the compressed bytes, reused.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "io/status.h"

namespace soffit {

enum class TiffCompression { kJpeg, kDeflate, kZstd, kNone };

const char* TiffCompressionName(TiffCompression c);

struct TiffTileFormat {
  TiffCompression compression = TiffCompression::kJpeg;
  int tile_size = 256;       // square tiles
  int channels = 3;          // samples per pixel as stored
  int bytes_per_sample = 1;  // 1, 2 or 4
  bool predictor = false;    // horizontal differencing (integer samples, lossless only)
  int level = 85;            // JPEG quality, deflate level (1..12) or zstd level (1..22)

  int64_t tile_bytes() const {
    return static_cast<int64_t>(tile_size) * tile_size * channels * bytes_per_sample;
  }
};

class TiffTileEncoder {
 public:
  explicit TiffTileEncoder(const TiffTileFormat& format);
  ~TiffTileEncoder();
  TiffTileEncoder(const TiffTileEncoder&) = delete;
  TiffTileEncoder& operator=(const TiffTileEncoder&) = delete;

  // `tile` holds one whole padded tile (format.tile_bytes() bytes); the predictor, when on,
  // overwrites it. `out` receives the stored bytes.
  Status Encode(uint8_t* tile, std::vector<uint8_t>* out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace soffit
