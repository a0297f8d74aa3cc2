// PNG encoding of tiles with libpng, for Deep Zoom's PNG tiles (which keep alpha, so no-data
// stays transparent in the viewer).
//
// Thread safety: an encoder is used by one thread at a time; libpng keeps no global state, so
// distinct encoders run at once. Memory: the output vector is reused across calls.
#pragma once

#include <cstdint>
#include <vector>

#include "io/status.h"

namespace soffit {

class PngEncoder {
 public:
  // `compression` is zlib's level 0..9 (6 is libpng's default; lower is faster).
  explicit PngEncoder(int compression) : compression_(compression) {}

  // Encodes `height` rows of `width` pixels, rows `stride` bytes apart, `channels` 1..4
  // interleaved (grey, grey+alpha, RGB, RGBA), `bits` 8 or 16 (16-bit samples in native byte
  // order), into `out` (replacing its contents).
  Status Encode(const uint8_t* pixels, int width, int height, int64_t stride, int channels,
                int bits, std::vector<uint8_t>* out);

 private:
  int compression_;
};

}  // namespace soffit
