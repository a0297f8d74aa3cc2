// ImageReader: reads rectangles of source images through one OpenImageIO ImageCache, so an
// input is never loaded whole and every stage shares one bounded pool of decoded pixels.
// The cache lives in the codec module (io/codecs.h), loaded and opened at the reader's first
// call, so a reader that is never asked costs nothing; a module that cannot be loaded is the
// error of every call (cache_bytes_used() then says 0).
//
// Memory: the ImageCache holds at most `cache_bytes` of decoded tiles (OpenImageIO's
// max_memory_MB; it may briefly exceed that by the tiles being read). Untiled inputs (JPEG,
// PNG, scanline TIFF) are cut into virtual tiles of full-width bands `autotile` rows high
// (autoscanline), so reading them top to bottom decodes each row once; reading such a file
// bottom-up makes OpenImageIO restart the decoder, which is slow but correct.
// Thread safety: every method may be called from any number of threads at once. Each reader
// owns OpenImageIO's per-thread state for its cache (one small record per thread that used
// it, freed with the reader), so readers may be created and destroyed one after another in
// a process whose threads outlive them (TBB workers, tests).
// Errors are values: a missing or unreadable file gives a Status naming it; the first
// failure of a file is remembered and returned again without retrying it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>

#include "io/pyramid_sink.h"
#include "io/status.h"

namespace soffit {

class ImageCacheCodec;  // io/codecs.h

struct ImageInfo {
  int64_t width = 0;
  int64_t height = 0;
  int channels = 0;
  int alpha_channel = -1;  // index of the alpha channel, -1 when none
  SampleType sample = SampleType::kUint8;  // the closest of soffit's sample types
  bool tiled = false;
};

struct ImageReaderOptions {
  int64_t cache_bytes = 256ll << 20;
  int autotile = 256;  // virtual tile height for untiled files
  // Whether files without MIP levels (JPEG, PNG, flat TIFF) get them made on demand, each
  // level a 2x2 reduction of the one above computed tile by tile through the cache (OIIO's
  // automip), so ReadLevel works on any input. Tiled, MIP-mapped files use their own levels.
  bool automip = false;
};

class ImageReader {
 public:
  explicit ImageReader(ImageReaderOptions options = {});
  ~ImageReader();
  ImageReader(const ImageReader&) = delete;
  ImageReader& operator=(const ImageReader&) = delete;

  Result<ImageInfo> Info(const std::filesystem::path& file) const;

  // Copies [x, x+w) x [y, y+h) (from the image's own top-left pixel, whatever data-window
  // origin the file records) of channels [channel_begin, channel_end) converted to `sample`
  // (integer samples scale to the full range of the target type, floats clamp to [0, 1]) into
  // `out`, rows `row_stride` bytes apart (0 = packed). Pixels outside the image read as 0.
  Status Read(const std::filesystem::path& file, int64_t x, int64_t y, int64_t w, int64_t h,
              int channel_begin, int channel_end, SampleType sample, void* out,
              int64_t row_stride = 0) const;

  // Level `level` of the file's MIP chain (0 = full resolution, as Info): its size, or an
  // error when the file has no such level (without automip, an unmipped file has level 0
  // only). Each level is max(1, floor(size / 2)) of the one above.
  Result<ImageInfo> LevelInfo(const std::filesystem::path& file, int level) const;
  // As Read, from MIP level `level`; coordinates are that level's pixels.
  Status ReadLevel(const std::filesystem::path& file, int level, int64_t x, int64_t y, int64_t w,
                   int64_t h, int channel_begin, int channel_end, SampleType sample, void* out,
                   int64_t row_stride = 0) const;

  // Bytes of decoded pixels the ImageCache holds now (OpenImageIO keeps no peak; callers
  // that need one sample this after their reads).
  int64_t cache_bytes_used() const;

  // Frees every decoded tile and closes the files (a later read opens and decodes again), for
  // a caller that has finished reading and goes on to other work in the same process. Must not
  // overlap with any other call on this reader.
  void ReleaseCache() const;

 private:
  Result<ImageCacheCodec*> Cache() const;

  ImageReaderOptions options_;
  mutable std::once_flag open_;
  mutable std::unique_ptr<ImageCacheCodec> cache_;
  mutable Status open_error_;
};

}  // namespace soffit
