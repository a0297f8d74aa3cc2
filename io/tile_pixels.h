// Pixel helpers the pyramid writers share: flattening alpha onto a background (for formats
// without alpha, JPEG above all) and padding a partial edge tile to full tile size.
//
// All functions are pure and thread safe; buffers are the caller's.
#pragma once

#include <array>
#include <cstdint>

namespace soffit {

// Composites `n` unassociated grey+alpha (channels == 2) or RGBA (channels == 4) 8-bit pixels
// over `background` (RGB; grey uses background[0]) and writes channels - 1 samples per pixel:
// out = (c * a + bg * (255 - a)) / 255, so alpha 0 ("no data") becomes the background and
// alpha 255 keeps the colour unchanged. `src` and `dst` may be the same buffer.
void FlattenAlpha(const uint8_t* src, int64_t n, int channels,
                  const std::array<uint8_t, 3>& background, uint8_t* dst);

// Copies a w x h block (rows of w * pixel_bytes bytes, no padding) into the top-left of a
// tile_w x tile_h tile (rows tile_w * pixel_bytes apart) and fills the rest by repeating the
// last column and the last row. Edge replication keeps JPEG and the predictor from spending
// bits on a hard edge that no reader displays, and keeps chroma subsampling from bleeding a
// foreign colour into the last real pixels.
void PadTile(const uint8_t* src, int w, int h, int pixel_bytes, int tile_w, int tile_h,
             uint8_t* dst);

}  // namespace soffit
