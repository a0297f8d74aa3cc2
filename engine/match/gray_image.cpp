#include "engine/match/gray_image.h"

#include <cstring>
#include <system_error>

#include "engine/check.h"
#include "io/codecs.h"

namespace soffit {

GrayImage::GrayImage(int width, int height)
    : width_(width), height_(height), pixels_(static_cast<size_t>(width) * height, 0) {
  SOFFIT_CHECK(width >= 0 && height >= 0, "negative image size " << width << "x" << height);
}

GrayImage GrayImage::CopyOf(const GrayImageView& view) {
  GrayImage image(view.width, view.height);
  for (int y = 0; y < view.height; ++y) {
    std::memcpy(image.mutable_row(y), view.row(y), static_cast<size_t>(view.width));
  }
  return image;
}

Result<GrayImage> GrayImage::Read(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return Status::NotFound(path.string() + ": no such file");
  }
  Result<const CodecTable*> codecs = Codecs();
  if (!codecs.ok()) return codecs.status();
  Result<Pixels8> grey = (*codecs)->read_grey(path);
  if (!grey.ok()) return grey.status();
  GrayImage image;
  image.width_ = grey->width;
  image.height_ = grey->height;
  image.pixels_ = std::move(grey->data);
  return image;
}

}  // namespace soffit
