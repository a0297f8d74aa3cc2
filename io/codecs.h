// The image codecs of the big libraries, OpenImageIO and OpenCV's imgcodecs, in a module that
// soffit loads the first time it needs one (libsoffit_codecs.so, built from io/codecs/).
//
// Why a module: Debian's OpenImageIO links about 260 shared libraries (FFmpeg, GDAL, DCMTK,
// OpenVDB, ...). Linked into the executable, the dynamic loader resolves all of them before
// main(): 0.3 s of every run on a 2-core machine, a quarter of `soffit blend`'s time on the
// bench sets. soffit's own readers and writers (libtiff, libjpeg, libpng) cover what the
// blend, the pyramid writers and the tile store read and write, so a run that never opens a
// JPEG survey frame or a foreign format never pays for them (docs/building.md, "The codec
// module").
//
// Everything soffit asks of those libraries goes through CodecTable; the callers are
// ImageReader (io/image_reader.h), the survey's image check (io/image_check.h), the crack
// stage's resolution tags, the synthetic survey's frame files and GrayImage::Read.
//
// Loading: Codecs() dlopens the module once per process, on the first call (thread safe), from
// the executable's folder or else where this build put it; it is never unloaded. A missing or
// mismatched module is an error naming the file, returned by every call that needs it.
// Contract of the table's functions: as the callers' documented ones (each caller's header);
// all may be called from any number of threads at once. Objects they return are owned by the
// caller and freed by the module's code (virtual destructors).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "io/image_reader.h"
#include "io/status.h"

namespace soffit {

// An ImageReader's ImageCache: the reader's methods (io/image_reader.h), same contract.
class ImageCacheCodec {
 public:
  virtual ~ImageCacheCodec() = default;
  virtual Result<ImageInfo> LevelInfo(const std::filesystem::path& file, int level) = 0;
  virtual Status ReadLevel(const std::filesystem::path& file, int level, int64_t x, int64_t y,
                           int64_t w, int64_t h, int channel_begin, int channel_end,
                           SampleType sample, void* out, int64_t row_stride) = 0;
  virtual int64_t cache_bytes_used() = 0;
  virtual void ReleaseCache() = 0;
};

// What an image file's header says.
struct ImageHeader {
  int width = 0, height = 0, channels = 0;
  std::string format;           // OpenImageIO's format name: "jpeg", "png", "tiff", ...
  float x_resolution = 0;       // XResolution, 0 when absent
  std::string resolution_unit;  // ResolutionUnit as OpenImageIO names it ("in", "cm", ...)
};

// An 8-bit JPEG or PNG written row by row (one thread).
class ScanlineEncoder {
 public:
  virtual ~ScanlineEncoder() = default;
  // Errors: the reason only ("write failed: ..."); the caller names the file.
  virtual Status WriteRow(int y, const uint8_t* row) = 0;
  virtual Status Close() = 0;
};

// A whole decoded image, 8-bit samples, interleaved, rows packed.
struct Pixels8 {
  int width = 0, height = 0, channels = 0;
  std::vector<uint8_t> data;
};

// Bumped whenever CodecTable or the classes above change.
constexpr int kCodecAbiVersion = 1;

struct CodecTable {
  int abi_version = kCodecAbiVersion;
  // OpenImageIO's ImageCache with `options` (never null).
  std::unique_ptr<ImageCacheCodec> (*open_cache)(const ImageReaderOptions& options) = nullptr;
  // The header of any image OpenImageIO reads; Invalid "FILE: cannot read image: WHY" when it
  // cannot (the file's existence is the caller's check).
  Result<ImageHeader> (*read_header)(const std::filesystem::path& file) = nullptr;
  // A JPEG ("jpeg", with `jpeg_quality` 1-100) or PNG ("png") encoder writing `file`.
  // Errors: the reason only; the caller names the file.
  Result<std::unique_ptr<ScanlineEncoder>> (*create_encoder)(const std::filesystem::path& file,
                                                             const std::string& format, int width,
                                                             int height, int channels,
                                                             int jpeg_quality) = nullptr;
  // Any image OpenImageIO reads, whole, as 8-bit samples. Errors name the file.
  Result<Pixels8> (*read_pixels8)(const std::filesystem::path& file) = nullptr;
  // Any image OpenCV reads, whole, as 8-bit grey (cv::imread, IMREAD_GRAYSCALE, no EXIF
  // rotation). Errors name the file.
  Result<Pixels8> (*read_grey)(const std::filesystem::path& file) = nullptr;
};

// The module's table, loading the module on the first call.
Result<const CodecTable*> Codecs();

}  // namespace soffit
