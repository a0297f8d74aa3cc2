#include "engine/match/gray_image.h"

#include <cstring>
#include <system_error>

#include <opencv2/imgcodecs.hpp>

#include "engine/check.h"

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
  cv::Mat mat;
  try {
    // Pixels as the sensor recorded them: an EXIF rotation would no longer fit the camera's
    // calibration, and the rest of soffit (OpenImageIO) does not apply it either.
    mat = cv::imread(path.string(), cv::IMREAD_GRAYSCALE | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    return Status::Invalid(path.string() + ": cannot read image (" + e.err + ")");
  }
  if (mat.empty() || mat.type() != CV_8UC1) {
    return Status::Invalid(path.string() + ": cannot read image (not an image file, or corrupt)");
  }
  return CopyOf({mat.cols, mat.rows, static_cast<int64_t>(mat.step[0]), mat.ptr<uint8_t>(0)});
}

}  // namespace soffit
