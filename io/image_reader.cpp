#include "io/image_reader.h"

#include "io/codecs.h"

namespace soffit {

ImageReader::ImageReader(ImageReaderOptions options) : options_(options) {}
ImageReader::~ImageReader() = default;

Result<ImageCacheCodec*> ImageReader::Cache() const {
  std::call_once(open_, [this] {
    Result<const CodecTable*> codecs = Codecs();
    if (!codecs.ok()) {
      open_error_ = codecs.status();
      return;
    }
    cache_ = (*codecs)->open_cache(options_);
  });
  if (cache_ == nullptr) return open_error_;
  return cache_.get();
}

Result<ImageInfo> ImageReader::Info(const std::filesystem::path& file) const {
  return LevelInfo(file, 0);
}

Result<ImageInfo> ImageReader::LevelInfo(const std::filesystem::path& file, int level) const {
  Result<ImageCacheCodec*> cache = Cache();
  if (!cache.ok()) return cache.status();
  return (*cache)->LevelInfo(file, level);
}

Status ImageReader::Read(const std::filesystem::path& file, int64_t x, int64_t y, int64_t w,
                         int64_t h, int channel_begin, int channel_end, SampleType sample,
                         void* out, int64_t row_stride) const {
  return ReadLevel(file, 0, x, y, w, h, channel_begin, channel_end, sample, out, row_stride);
}

Status ImageReader::ReadLevel(const std::filesystem::path& file, int level, int64_t x, int64_t y,
                              int64_t w, int64_t h, int channel_begin, int channel_end,
                              SampleType sample, void* out, int64_t row_stride) const {
  Result<ImageCacheCodec*> cache = Cache();
  if (!cache.ok()) return cache.status();
  return (*cache)->ReadLevel(file, level, x, y, w, h, channel_begin, channel_end, sample, out,
                             row_stride);
}

int64_t ImageReader::cache_bytes_used() const {
  Result<ImageCacheCodec*> cache = Cache();
  return cache.ok() ? (*cache)->cache_bytes_used() : 0;
}

void ImageReader::ReleaseCache() const {
  Result<ImageCacheCodec*> cache = Cache();
  if (cache.ok()) (*cache)->ReleaseCache();
}

}  // namespace soffit
