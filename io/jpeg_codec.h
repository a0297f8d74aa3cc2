// JPEG encoding of 8-bit grey or RGB tiles with libjpeg(-turbo), for the pyramid writers.
//
// Two kinds of stream:
//   - kInterchange: a complete JPEG file (JFIF header, tables included), as a Deep Zoom tile
//     is served to a browser.
//   - kAbbreviated: no JFIF header and no tables, as JPEG-in-TIFF (TIFF Technical Note 2)
//     stores tiles: the tables live once in the TIFF's JPEGTables tag, written from
//     TablesStream(). Every encoder of the same quality and channel count uses the very same
//     tables (libjpeg's standard Huffman tables, no per-tile optimisation), so any tile can be
//     decoded with the one JPEGTables stream; that is what lets tiles be encoded on many
//     threads and copied raw into the final file.
// RGB input is stored as YCbCr with 4:2:0 chroma subsampling (libjpeg's default), grey as one
// component.
//
// Thread safety: an encoder owns a libjpeg compressor and is used by one thread at a time;
// give each thread its own. Encoders hold no global state, so any number may run at once.
// Memory: the output vector is reused across calls (it grows to the largest tile seen).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "io/status.h"

namespace soffit {

class JpegEncoder {
 public:
  enum class Stream { kInterchange, kAbbreviated };

  // `channels` is 1 (grey) or 3 (RGB); `quality` 1..100 as libjpeg's jpeg_set_quality.
  JpegEncoder(int quality, int channels, Stream stream);
  ~JpegEncoder();
  JpegEncoder(const JpegEncoder&) = delete;
  JpegEncoder& operator=(const JpegEncoder&) = delete;

  // Encodes `height` rows of `width` pixels, rows `stride` bytes apart, into `out` (replacing
  // its contents).
  Status Encode(const uint8_t* pixels, int width, int height, int64_t stride,
                std::vector<uint8_t>* out);

  // The tables-only stream (SOI, DQT, DHT, EOI) that abbreviated streams of this quality and
  // channel count are decoded with: TIFF's JPEGTables tag.
  static Result<std::vector<uint8_t>> TablesStream(int quality, int channels);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace soffit
