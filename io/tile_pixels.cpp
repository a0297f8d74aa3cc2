#include "io/tile_pixels.h"

#include <cstring>

namespace soffit {

void FlattenAlpha(const uint8_t* src, int64_t n, int channels,
                  const std::array<uint8_t, 3>& background, uint8_t* dst) {
  const int colour = channels - 1;
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* p = src + i * channels;
    uint8_t* q = dst + i * colour;
    const uint32_t a = p[colour];
    // Written forwards, dst never overtakes src (colour < channels), so in place is safe.
    if (a == 255) {
      for (int c = 0; c < colour; ++c) q[c] = p[c];
    } else {
      for (int c = 0; c < colour; ++c) {
        const uint32_t v = p[c] * a + background[static_cast<size_t>(c)] * (255 - a);
        q[c] = static_cast<uint8_t>((v + 127) / 255);
      }
    }
  }
}

void PadTile(const uint8_t* src, int w, int h, int pixel_bytes, int tile_w, int tile_h,
             uint8_t* dst) {
  const size_t row_bytes = static_cast<size_t>(w) * pixel_bytes;
  const size_t tile_row_bytes = static_cast<size_t>(tile_w) * pixel_bytes;
  for (int y = 0; y < h; ++y) {
    uint8_t* out = dst + y * tile_row_bytes;
    std::memcpy(out, src + y * row_bytes, row_bytes);
    const uint8_t* last = out + row_bytes - pixel_bytes;
    for (int x = w; x < tile_w; ++x) std::memcpy(out + x * pixel_bytes, last, pixel_bytes);
  }
  const uint8_t* last_row = dst + (h - 1) * tile_row_bytes;
  for (int y = h; y < tile_h; ++y) std::memcpy(dst + y * tile_row_bytes, last_row, tile_row_bytes);
}

}  // namespace soffit
