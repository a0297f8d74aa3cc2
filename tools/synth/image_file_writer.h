// Streams an 8-bit image to disk row by row (JPEG or PNG, through OpenImageIO), so a frame
// never has to be held whole, and publishes it atomically: the pixels go to a temporary name
// and Commit() renames it into place (io/atomic_file.h). Also reads an image back, for tests
// and checks.
//
// Thread safety: one writer per thread; writers of different files may run concurrently.
// Memory: OpenImageIO's codec state (a few rows).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>

#include "io/status.h"
#include "tools/synth/raster.h"

namespace soffit {

class ImageFileWriter {
 public:
  ~ImageFileWriter();
  ImageFileWriter(const ImageFileWriter&) = delete;
  ImageFileWriter& operator=(const ImageFileWriter&) = delete;

  // The format follows `path`'s extension (.jpg/.jpeg or .png); `jpeg_quality` is 1-100.
  static Result<std::unique_ptr<ImageFileWriter>> Open(const std::filesystem::path& path, int width,
                                                       int height, int channels,
                                                       int jpeg_quality = 92);
  // Rows must come in order, 0 to height - 1, each width * channels bytes.
  Status WriteRow(int y, const uint8_t* row);
  // Closes the file and renames it into place. Without Commit() nothing appears at `path`.
  Status Commit();

 private:
  struct Impl;
  explicit ImageFileWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Reads a whole 8-bit image (any format OpenImageIO reads), converting to 8 bits if needed.
Result<Raster8> ReadImageFile(const std::filesystem::path& path);

}  // namespace soffit
