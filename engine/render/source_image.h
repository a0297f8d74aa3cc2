// SourceImage: a survey image as rendering reads it, RGB rectangles of any MIP level as
// integer codes through the shared ImageReader (io/image_reader.h), with the table that turns
// those codes into linear light (engine/render/srgb_transfer.h). 8-bit files are read as 8-bit
// codes (the ImageCache holds them so; no conversion, half the buffer), anything else as
// 16-bit codes.
//
// Grey sources (1 or 2 channels) are read as R = G = B; an alpha channel is ignored (the
// footprint and the validity mask say where an image has data). Integer samples are sRGB,
// float samples linear (clamped to [0, 1] by the reader).
//
// Thread safety: immutable after Open; Read may be called from any number of threads (the
// reader is thread safe). Memory: none of its own; the caller's buffer.
#pragma once

#include <cstdint>
#include <filesystem>

#include "io/image_reader.h"
#include "io/status.h"

namespace soffit {

class SourceImage {
 public:
  // Reads the file's header. `expected_width/height` (> 0) are the camera's: a file of another
  // size is an error naming it, since every mapping assumes the camera's pixel grid.
  static Result<SourceImage> Open(const ImageReader& reader, const std::filesystem::path& file,
                                  int64_t expected_width, int64_t expected_height);

  const std::filesystem::path& file() const { return file_; }
  int64_t width() const { return width_; }
  int64_t height() const { return height_; }
  bool linear() const { return linear_; }
  // Whether ReadRgb gives uint8_t codes (else uint16_t).
  bool eight_bit() const { return eight_bit_; }
  int bytes_per_sample() const { return eight_bit_ ? 1 : 2; }
  // Code -> linear light for what ReadRgb returns (256 or 65536 entries).
  const float* decode_table() const;

  // The size of MIP level `level` (fails when the file has no such level).
  Status LevelSize(const ImageReader& reader, int level, int64_t* w, int64_t* h) const;
  // [x, x+w) x [y, y+h) of `level` as 3 codes per pixel (uint8_t when eight_bit(), else
  // uint16_t), packed rows. The rectangle must lie inside the level.
  Status ReadRgb(const ImageReader& reader, int level, int64_t x, int64_t y, int64_t w, int64_t h,
                 void* out) const;

 private:
  std::filesystem::path file_;
  int64_t width_ = 0;
  int64_t height_ = 0;
  int channels_ = 3;
  bool linear_ = false;
  bool eight_bit_ = true;
};

}  // namespace soffit
