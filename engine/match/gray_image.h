// Grey 8-bit images as the matcher sees them: a borrowed view and an owning buffer.
//
// Matching works on one 8-bit grey channel (colour adds little to concrete texture and triples
// the cost). GrayImageView borrows pixels the caller owns (a decoded image, a tile, a
// cv::Mat's data), so no copy is made to hand an image in; GrayImage owns its pixels and is
// what the pyramid keeps. Pixel convention as everywhere in soffit: the centre of the top-left
// pixel is (0, 0), x to the right, y down.
// Thread safety: plain values; concurrent reads are safe, as is reading a GrayImageView while
// nobody writes the pixels it points at.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "io/status.h"

namespace soffit {

struct GrayImageView {
  int width = 0;
  int height = 0;
  int64_t stride = 0;             // bytes from one row to the next (>= width)
  const uint8_t* data = nullptr;  // not owned; must outlive every use of the view

  bool empty() const { return width <= 0 || height <= 0 || data == nullptr; }
  const uint8_t* row(int y) const { return data + y * stride; }
  uint8_t at(int x, int y) const { return row(y)[x]; }
};

class GrayImage {
 public:
  GrayImage() = default;
  GrayImage(int width, int height);  // zero-filled, stride == width
  static GrayImage CopyOf(const GrayImageView& view);

  // Reads any format OpenCV decodes (JPEG, PNG, TIFF, PGM, ...) and converts it to 8-bit grey
  // (cv::imread, in the codec module: io/codecs.h).
  // NotFound when the file is missing; Invalid when it cannot be decoded. Messages start with
  // the path.
  static Result<GrayImage> Read(const std::filesystem::path& path);

  int width() const { return width_; }
  int height() const { return height_; }
  bool empty() const { return pixels_.empty(); }
  uint8_t* mutable_data() { return pixels_.data(); }
  const uint8_t* data() const { return pixels_.data(); }
  uint8_t* mutable_row(int y) { return pixels_.data() + static_cast<size_t>(y) * width_; }
  GrayImageView view() const { return {width_, height_, width_, pixels_.data()}; }
  int64_t bytes() const { return static_cast<int64_t>(pixels_.size()); }

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<uint8_t> pixels_;
};

}  // namespace soffit
