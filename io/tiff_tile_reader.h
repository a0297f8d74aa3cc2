// TiffTileReader: whole tiles of a tiled TIFF, decoded by libtiff straight into the caller's
// memory. It is the fast path of `soffit pyramid` for the commonest large input, a tiled
// (Big)TIFF whose tiles match the pyramid's: no ImageCache copy, and JPEG-in-TIFF decoded to
// RGB by libjpeg itself, where OpenImageIO 2.4 takes libtiff's RGBA route for YCbCr (an RGBA
// raster, upside down, then converted and copied again: about a fifth of the pyramid's CPU
// time on a JPEG input).
//
// What it reads: tiled, contiguous planes, square tiles of the size asked for, 1 (grey) or 3
// (RGB, or YCbCr with JPEG compression) unsigned samples of the bit depth asked for, top-left
// orientation and no position offset. Open() returns nullptr for anything else (not an error):
// the caller falls back to ImageReader, which reads everything.
// Pixels: as ImageReader reads them (libjpeg's RGB for JPEG YCbCr, samples as stored
// otherwise); an edge tile is decoded whole, its part past the image as the file stores it.
// Thread safety: ReadTile may be called from any number of threads at once; each thread gets
// its own libtiff handle on first use (libtiff handles are single-threaded). Memory: one
// handle per thread that read (a few tens of KB each, plus libjpeg's state).
// Errors: ReadTile returns a Status naming the file and the tile.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>

#include "io/image_reader.h"
#include "io/pyramid_sink.h"
#include "io/status.h"

namespace soffit {

class TiffTileReader {
 public:
  // A reader when `file` is a TIFF of the kind above with tiles of tile_size x tile_size
  // holding `channels` samples of `sample`; nullptr otherwise.
  static std::unique_ptr<TiffTileReader> Open(const std::filesystem::path& file, int tile_size,
                                              int channels, SampleType sample);
  ~TiffTileReader();
  TiffTileReader(const TiffTileReader&) = delete;
  TiffTileReader& operator=(const TiffTileReader&) = delete;

  // Decodes tile (tx, ty) into `out`: tile_size rows of tile_size pixels, packed.
  Status ReadTile(int64_t tx, int64_t ty, void* out) const;
  int64_t tile_bytes() const { return tile_bytes_; }
  // The image as ImageReader::Info describes it (tiled, no alpha), so a caller that reads
  // through this reader alone needs no ImageReader, and so no codec module (io/codecs.h).
  const ImageInfo& info() const { return info_; }

 private:
  class Handles;
  TiffTileReader(std::filesystem::path file, int tile_size, int64_t tile_bytes, bool jpeg_rgb,
                 ImageInfo info);

  std::filesystem::path file_;
  int tile_size_;
  int64_t tile_bytes_;
  bool jpeg_rgb_;  // JPEG with YCbCr: ask libjpeg for RGB
  ImageInfo info_;
  std::unique_ptr<Handles> handles_;
};

}  // namespace soffit
