#include "engine/render/source_image.h"

#include <string>
#include <vector>

#include "engine/render/srgb_transfer.h"

namespace soffit {
namespace {

const float* SrgbToLinear8Table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(256);
    for (int i = 0; i < 256; ++i) t[i] = SrgbToLinear16Table()[i * 257];
    return t;
  }();
  return table.data();
}

const float* LinearCode16Table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (int i = 0; i < 65536; ++i) t[i] = static_cast<float>(i / 65535.0);
    return t;
  }();
  return table.data();
}

}  // namespace

Result<SourceImage> SourceImage::Open(const ImageReader& reader, const std::filesystem::path& file,
                                      int64_t expected_width, int64_t expected_height) {
  Result<ImageInfo> info = reader.Info(file);
  if (!info.ok()) return info.status();
  if (expected_width > 0 && (info->width != expected_width || info->height != expected_height)) {
    return Status::Invalid(file.string() + ": image is " + std::to_string(info->width) + "x" +
                           std::to_string(info->height) + " but its camera says " +
                           std::to_string(expected_width) + "x" + std::to_string(expected_height));
  }
  SourceImage s;
  s.file_ = file;
  s.width_ = info->width;
  s.height_ = info->height;
  s.channels_ = info->channels >= 3 ? 3 : 1;
  s.linear_ = info->sample == SampleType::kFloat32;
  s.eight_bit_ = info->sample == SampleType::kUint8;
  return s;
}

const float* SourceImage::decode_table() const {
  if (eight_bit_) return SrgbToLinear8Table();
  return linear_ ? LinearCode16Table() : SrgbToLinear16Table();
}

Status SourceImage::LevelSize(const ImageReader& reader, int level, int64_t* w, int64_t* h) const {
  if (level == 0) {
    *w = width_;
    *h = height_;
    return Status::Ok();
  }
  Result<ImageInfo> info = reader.LevelInfo(file_, level);
  if (!info.ok()) return info.status();
  *w = info->width;
  *h = info->height;
  return Status::Ok();
}

namespace {

// Grey read into the front of the buffer, spread from the back so no sample is overwritten
// before it is copied.
template <typename T>
void SpreadGrey(T* out, int64_t n) {
  for (int64_t i = n - 1; i >= 0; --i) {
    const T v = out[i];
    out[3 * i] = out[3 * i + 1] = out[3 * i + 2] = v;
  }
}

}  // namespace

Status SourceImage::ReadRgb(const ImageReader& reader, int level, int64_t x, int64_t y, int64_t w,
                            int64_t h, void* out) const {
  const SampleType type = eight_bit_ ? SampleType::kUint8 : SampleType::kUint16;
  if (channels_ == 3) return reader.ReadLevel(file_, level, x, y, w, h, 0, 3, type, out);
  SOFFIT_RETURN_IF_ERROR(reader.ReadLevel(file_, level, x, y, w, h, 0, 1, type, out));
  if (eight_bit_) {
    SpreadGrey(static_cast<uint8_t*>(out), w * h);
  } else {
    SpreadGrey(static_cast<uint16_t*>(out), w * h);
  }
  return Status::Ok();
}

}  // namespace soffit
