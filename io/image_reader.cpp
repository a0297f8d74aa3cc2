#include "io/image_reader.h"

#include <mutex>
#include <string>
#include <unordered_map>

#include <OpenImageIO/imagecache.h>
#include <tbb/enumerable_thread_specific.h>

namespace soffit {
namespace {

OIIO::TypeDesc ToTypeDesc(SampleType t) {
  switch (t) {
    case SampleType::kUint8: return OIIO::TypeDesc::UINT8;
    case SampleType::kUint16: return OIIO::TypeDesc::UINT16;
    case SampleType::kFloat32: return OIIO::TypeDesc::FLOAT;
  }
  return OIIO::TypeDesc::UINT8;
}

SampleType FromTypeDesc(OIIO::TypeDesc t) {
  if (t.basetype == OIIO::TypeDesc::UINT8 || t.basetype == OIIO::TypeDesc::INT8) {
    return SampleType::kUint8;
  }
  if (t.basetype == OIIO::TypeDesc::UINT16 || t.basetype == OIIO::TypeDesc::INT16) {
    return SampleType::kUint16;
  }
  return SampleType::kFloat32;
}

std::string LastError(OIIO::ImageCache* cache) {
  std::string e = cache->geterror();
  if (e.empty()) e = "unknown error";
  while (!e.empty() && e.back() == '\n') e.pop_back();
  const auto nl = e.find('\n');
  return nl == std::string::npos ? e : e.substr(0, nl);
}

}  // namespace

class ImageReader::Impl {
 public:
  explicit Impl(const ImageReaderOptions& options) : cache_(OIIO::ImageCache::create(false)) {
    cache_->attribute("max_memory_MB", static_cast<float>(options.cache_bytes / (1024.0 * 1024.0)));
    cache_->attribute("autotile", options.autotile);
    cache_->attribute("autoscanline", 1);
    cache_->attribute("automip", options.automip ? 1 : 0);
    // soffit handles alpha itself; keep samples as stored.
    cache_->attribute("unassociatedalpha", 1);
    // Failed files are reported by us, once; don't let OIIO print to the terminal.
    cache_->attribute("failure_retries", 0);
  }
  ~Impl() {
    for (OIIO::ImageCache::Perthread* p : perthread_) {
      if (p != nullptr) cache_->destroy_thread_info(p);
    }
    OIIO::ImageCache::destroy(cache_, true);
  }

  // The calling thread's OpenImageIO state for this cache. It is owned here rather than left
  // to OpenImageIO's thread-specific pointers, which 2.4 keys by the cache's address: a reader
  // created where a destroyed one lived would otherwise find the old one's state (and its
  // dangling file pointers) on every thread that had used both.
  OIIO::ImageCache::Perthread* Thread() const {
    OIIO::ImageCache::Perthread*& p = perthread_.local();
    if (p == nullptr) p = cache_->create_thread_info();
    return cache_->get_perthread_info(p);
  }

  Status Remembered(const std::string& key) const {
    std::lock_guard lock(mutex_);
    auto it = failures_.find(key);
    return it == failures_.end() ? Status::Ok() : it->second;
  }
  Status Remember(const std::string& key, Status s) const {
    std::lock_guard lock(mutex_);
    return failures_.emplace(key, std::move(s)).first->second;
  }

  OIIO::ImageCache* cache_;
  mutable tbb::enumerable_thread_specific<OIIO::ImageCache::Perthread*> perthread_{nullptr};
  mutable std::mutex mutex_;
  mutable std::unordered_map<std::string, Status> failures_;
};

ImageReader::ImageReader(ImageReaderOptions options) : impl_(std::make_unique<Impl>(options)) {}
ImageReader::~ImageReader() = default;

Result<ImageInfo> ImageReader::Info(const std::filesystem::path& file) const {
  return LevelInfo(file, 0);
}

Result<ImageInfo> ImageReader::LevelInfo(const std::filesystem::path& file, int level) const {
  const std::string key = file.string();
  SOFFIT_RETURN_IF_ERROR(impl_->Remembered(key));
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) {
    return impl_->Remember(key, Status::NotFound(key + ": image file does not exist"));
  }
  OIIO::ImageCache::Perthread* thread = impl_->Thread();
  OIIO::ImageCache::ImageHandle* handle =
      impl_->cache_->get_image_handle(OIIO::ustring(key), thread);
  OIIO::ImageSpec spec;
  if (handle == nullptr || !impl_->cache_->get_imagespec(handle, thread, spec)) {
    return impl_->Remember(key, Status::Invalid(key + ": cannot read image: " +
                                                LastError(impl_->cache_)));
  }
  if (level > 0) {
    // A missing level is the caller's question, not a broken file: not remembered.
    const OIIO::ImageSpec* ls = impl_->cache_->imagespec(handle, thread, 0, level);
    if (ls == nullptr) {
      (void)impl_->cache_->geterror();
      return Status::Invalid(key + ": no MIP level " + std::to_string(level));
    }
    spec = *ls;
  }
  ImageInfo info;
  info.width = spec.width;
  info.height = spec.height;
  info.channels = spec.nchannels;
  info.alpha_channel = spec.alpha_channel;
  info.sample = FromTypeDesc(spec.format);
  info.tiled = spec.tile_width > 0;
  return info;
}

Status ImageReader::Read(const std::filesystem::path& file, int64_t x, int64_t y, int64_t w,
                         int64_t h, int channel_begin, int channel_end, SampleType sample,
                         void* out, int64_t row_stride) const {
  return ReadLevel(file, 0, x, y, w, h, channel_begin, channel_end, sample, out, row_stride);
}

Status ImageReader::ReadLevel(const std::filesystem::path& file, int level, int64_t x, int64_t y,
                              int64_t w, int64_t h, int channel_begin, int channel_end,
                              SampleType sample, void* out, int64_t row_stride) const {
  const std::string key = file.string();
  SOFFIT_RETURN_IF_ERROR(impl_->Remembered(key));
  const OIIO::ustring name(key);
  // The reader's own per-thread state and a handle: OIIO's implicit per-thread state is keyed
  // by the cache's address and goes stale when a reader is recreated at the same address.
  OIIO::ImageCache::Perthread* thread = impl_->Thread();
  OIIO::ImageCache::ImageHandle* handle = impl_->cache_->get_image_handle(name, thread);
  // OpenImageIO addresses pixels in the data window, whose origin is not 0 for files that
  // carry one (a nona layer's TIFF XPOSITION, an EXR data window); we address the image
  // from its own top-left corner. imagespec() returns the cached spec without copying it.
  const OIIO::ImageSpec* spec =
      handle != nullptr ? impl_->cache_->imagespec(handle, thread, 0, level) : nullptr;
  if (spec == nullptr) {
    return impl_->Remember(key, Status::Invalid(key + ": cannot read image: " +
                                                LastError(impl_->cache_)));
  }
  x += spec->x;
  y += spec->y;
  const OIIO::stride_t pixel_bytes = (channel_end - channel_begin) * BytesPerSample(sample);
  const OIIO::stride_t ystride = row_stride > 0 ? row_stride : pixel_bytes * w;
  const bool ok = impl_->cache_->get_pixels(
      handle, thread, 0, level, static_cast<int>(x), static_cast<int>(x + w), static_cast<int>(y),
      static_cast<int>(y + h), 0, 1, channel_begin, channel_end, ToTypeDesc(sample), out,
      pixel_bytes, ystride);
  if (!ok) {
    return impl_->Remember(key, Status::Invalid(key + ": cannot read pixels: " +
                                                LastError(impl_->cache_)));
  }
  return Status::Ok();
}

int64_t ImageReader::cache_bytes_used() const {
  int64_t mem = 0;
  impl_->cache_->getattribute("stat:cache_memory_used", OIIO::TypeInt64, &mem);
  return mem;
}

void ImageReader::ReleaseCache() const { impl_->cache_->invalidate_all(true); }

}  // namespace soffit
