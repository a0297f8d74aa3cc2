// libsoffit_codecs.so: soffit's calls into OpenImageIO and OpenCV's imgcodecs, loaded on first
// use (io/codecs.h says why and how). Built as a module of its own: it sees only headers of
// io/, never its compiled code, so the executable and the module share no state but what
// they pass each other.
#include <OpenImageIO/imagecache.h>
#include <OpenImageIO/imageio.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <unordered_map>

#include "io/codecs.h"

namespace soffit {
namespace {

OIIO::TypeDesc ToTypeDesc(SampleType t) {
  switch (t) {
    case SampleType::kUint8:
      return OIIO::TypeDesc::UINT8;
    case SampleType::kUint16:
      return OIIO::TypeDesc::UINT16;
    case SampleType::kFloat32:
      return OIIO::TypeDesc::FLOAT;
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

class OiioImageCache final : public ImageCacheCodec {
 public:
  explicit OiioImageCache(const ImageReaderOptions& options)
      : cache_(OIIO::ImageCache::create(false)) {
    cache_->attribute("max_memory_MB", static_cast<float>(options.cache_bytes / (1024.0 * 1024.0)));
    cache_->attribute("autotile", options.autotile);
    cache_->attribute("autoscanline", 1);
    cache_->attribute("automip", options.automip ? 1 : 0);
    // soffit handles alpha itself; keep samples as stored.
    cache_->attribute("unassociatedalpha", 1);
    // Failed files are reported by us, once; don't let OIIO print to the terminal.
    cache_->attribute("failure_retries", 0);
  }
  ~OiioImageCache() override {
    for (OIIO::ImageCache::Perthread* p : perthread_) {
      if (p != nullptr) cache_->destroy_thread_info(p);
    }
    OIIO::ImageCache::destroy(cache_, true);
  }

  Result<ImageInfo> LevelInfo(const std::filesystem::path& file, int level) override;
  Status ReadLevel(const std::filesystem::path& file, int level, int64_t x, int64_t y, int64_t w,
                   int64_t h, int channel_begin, int channel_end, SampleType sample, void* out,
                   int64_t row_stride) override;
  int64_t cache_bytes_used() override {
    int64_t mem = 0;
    cache_->getattribute("stat:cache_memory_used", OIIO::TypeInt64, &mem);
    return mem;
  }
  void ReleaseCache() override { cache_->invalidate_all(true); }

 private:
  // The calling thread's OpenImageIO state for this cache. It is owned here rather than left
  // to OpenImageIO's thread-specific pointers, which 2.4 keys by the cache's address: a reader
  // created where a destroyed one lived would otherwise find the old one's state (and its
  // dangling file pointers) on every thread that had used both.
  OIIO::ImageCache::Perthread* Thread() {
    OIIO::ImageCache::Perthread*& p = perthread_.local();
    if (p == nullptr) p = cache_->create_thread_info();
    return cache_->get_perthread_info(p);
  }

  Status Remembered(const std::string& key) {
    std::lock_guard lock(mutex_);
    auto it = failures_.find(key);
    return it == failures_.end() ? Status::Ok() : it->second;
  }
  Status Remember(const std::string& key, Status s) {
    std::lock_guard lock(mutex_);
    return failures_.emplace(key, std::move(s)).first->second;
  }

  OIIO::ImageCache* cache_;
  tbb::enumerable_thread_specific<OIIO::ImageCache::Perthread*> perthread_{nullptr};
  std::mutex mutex_;
  std::unordered_map<std::string, Status> failures_;
};

Result<ImageInfo> OiioImageCache::LevelInfo(const std::filesystem::path& file, int level) {
  const std::string key = file.string();
  SOFFIT_RETURN_IF_ERROR(Remembered(key));
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) {
    return Remember(key, Status::NotFound(key + ": image file does not exist"));
  }
  OIIO::ImageCache::Perthread* thread = Thread();
  OIIO::ImageCache::ImageHandle* handle = cache_->get_image_handle(OIIO::ustring(key), thread);
  OIIO::ImageSpec spec;
  if (handle == nullptr || !cache_->get_imagespec(handle, thread, spec)) {
    return Remember(key, Status::Invalid(key + ": cannot read image: " + LastError(cache_)));
  }
  if (level > 0) {
    // A missing level is the caller's question, not a broken file: not remembered.
    const OIIO::ImageSpec* ls = cache_->imagespec(handle, thread, 0, level);
    if (ls == nullptr) {
      (void)cache_->geterror();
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

Status OiioImageCache::ReadLevel(const std::filesystem::path& file, int level, int64_t x, int64_t y,
                                 int64_t w, int64_t h, int channel_begin, int channel_end,
                                 SampleType sample, void* out, int64_t row_stride) {
  const std::string key = file.string();
  SOFFIT_RETURN_IF_ERROR(Remembered(key));
  const OIIO::ustring name(key);
  // The reader's own per-thread state and a handle: OIIO's implicit per-thread state is keyed
  // by the cache's address and goes stale when a reader is recreated at the same address.
  OIIO::ImageCache::Perthread* thread = Thread();
  OIIO::ImageCache::ImageHandle* handle = cache_->get_image_handle(name, thread);
  // OpenImageIO addresses pixels in the data window, whose origin is not 0 for files that
  // carry one (a nona layer's TIFF XPOSITION, an EXR data window); we address the image
  // from its own top-left corner. imagespec() returns the cached spec without copying it.
  const OIIO::ImageSpec* spec =
      handle != nullptr ? cache_->imagespec(handle, thread, 0, level) : nullptr;
  if (spec == nullptr) {
    return Remember(key, Status::Invalid(key + ": cannot read image: " + LastError(cache_)));
  }
  x += spec->x;
  y += spec->y;
  const OIIO::stride_t pixel_bytes = (channel_end - channel_begin) * BytesPerSample(sample);
  const OIIO::stride_t ystride = row_stride > 0 ? row_stride : pixel_bytes * w;
  const bool ok =
      cache_->get_pixels(handle, thread, 0, level, static_cast<int>(x), static_cast<int>(x + w),
                         static_cast<int>(y), static_cast<int>(y + h), 0, 1, channel_begin,
                         channel_end, ToTypeDesc(sample), out, pixel_bytes, ystride);
  if (!ok) {
    return Remember(key, Status::Invalid(key + ": cannot read pixels: " + LastError(cache_)));
  }
  return Status::Ok();
}

// OpenImageIO's one-line reason for a file it could not open, without its own "FILE: " prefix.
std::string OpenFailure(const std::filesystem::path& file) {
  std::string why = OIIO::geterror();
  if (why.empty()) why = "unknown format";
  while (!why.empty() && why.back() == '\n') why.pop_back();
  const auto pos = why.rfind(": ");
  if (pos != std::string::npos && why.find(file.string()) != std::string::npos) {
    why = why.substr(pos + 2);
  }
  return why;
}

Result<ImageHeader> ReadHeader(const std::filesystem::path& file) {
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return Status::Invalid(file.string() + ": cannot read image: " + OpenFailure(file));
  const OIIO::ImageSpec& spec = in->spec();
  ImageHeader h;
  h.width = spec.width;
  h.height = spec.height;
  h.channels = spec.nchannels;
  h.format = in->format_name();
  h.x_resolution = spec.get_float_attribute("XResolution", 0.f);
  h.resolution_unit = spec.get_string_attribute("ResolutionUnit", "");
  in->close();
  return h;
}

class OiioScanlineEncoder final : public ScanlineEncoder {
 public:
  explicit OiioScanlineEncoder(std::unique_ptr<OIIO::ImageOutput> out) : out_(std::move(out)) {}
  ~OiioScanlineEncoder() override {
    if (!closed_) out_->close();
  }
  Status WriteRow(int y, const uint8_t* row) override {
    if (!out_->write_scanline(y, 0, OIIO::TypeDesc::UINT8, row)) {
      return Status::IoError("write failed: " + out_->geterror());
    }
    return Status::Ok();
  }
  Status Close() override {
    closed_ = true;
    if (!out_->close()) return Status::IoError("write failed: " + out_->geterror());
    return Status::Ok();
  }

 private:
  std::unique_ptr<OIIO::ImageOutput> out_;
  bool closed_ = false;
};

Result<std::unique_ptr<ScanlineEncoder>> CreateEncoder(const std::filesystem::path& file,
                                                       const std::string& format, int width,
                                                       int height, int channels, int jpeg_quality) {
  // The plugin is chosen by format name: the caller's temporary file has no image extension.
  std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(format);
  if (!out) {
    return Status::Internal("OpenImageIO has no " + format + " writer: " + OIIO::geterror());
  }
  OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
  if (format == "jpeg") spec.attribute("Compression", "jpeg:" + std::to_string(jpeg_quality));
  if (!out->open(file.string(), spec)) return Status::IoError("cannot create: " + out->geterror());
  return std::unique_ptr<ScanlineEncoder>(new OiioScanlineEncoder(std::move(out)));
}

Result<Pixels8> ReadPixels8(const std::filesystem::path& file) {
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return Status::IoError(file.string() + ": cannot read: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  Pixels8 p;
  p.width = spec.width;
  p.height = spec.height;
  p.channels = spec.nchannels;
  p.data.resize(static_cast<size_t>(p.width) * p.height * p.channels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, p.data.data())) {
    return Status::IoError(file.string() + ": cannot decode: " + in->geterror());
  }
  in->close();
  return p;
}

Result<Pixels8> ReadGrey(const std::filesystem::path& file) {
  cv::Mat mat;
  try {
    // Pixels as the sensor recorded them: an EXIF rotation would no longer fit the camera's
    // calibration, and the rest of soffit (OpenImageIO) does not apply it either.
    mat = cv::imread(file.string(), cv::IMREAD_GRAYSCALE | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    return Status::Invalid(file.string() + ": cannot read image (" + e.err + ")");
  }
  if (mat.empty() || mat.type() != CV_8UC1) {
    return Status::Invalid(file.string() + ": cannot read image (not an image file, or corrupt)");
  }
  Pixels8 p;
  p.width = mat.cols;
  p.height = mat.rows;
  p.channels = 1;
  p.data.resize(static_cast<size_t>(p.width) * p.height);
  for (int y = 0; y < p.height; ++y) {
    std::copy_n(mat.ptr<uint8_t>(y), p.width, p.data.data() + static_cast<size_t>(y) * p.width);
  }
  return p;
}

std::unique_ptr<ImageCacheCodec> OpenCache(const ImageReaderOptions& options) {
  return std::make_unique<OiioImageCache>(options);
}

}  // namespace
}  // namespace soffit

extern "C" __attribute__((visibility("default"))) const soffit::CodecTable* soffit_codec_table() {
  static const soffit::CodecTable table = [] {
    soffit::CodecTable t;
    t.open_cache = &soffit::OpenCache;
    t.read_header = &soffit::ReadHeader;
    t.create_encoder = &soffit::CreateEncoder;
    t.read_pixels8 = &soffit::ReadPixels8;
    t.read_grey = &soffit::ReadGrey;
    return t;
  }();
  return &table;
}
