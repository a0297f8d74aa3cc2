#include "io/tiff_tile_reader.h"

#include <tbb/enumerable_thread_specific.h>
#include <tiffio.h>

#include <string>

#include "io/tiff_open.h"

namespace soffit {
namespace {

// Quiet (io/tiff_open.h): failures come back as Status from ReadTile, and Open() falls back
// on anything it does not recognise.
TIFF* OpenQuietly(const std::filesystem::path& file) {
  return OpenTiffQuietly(file, "rm", nullptr);
}

}  // namespace

class TiffTileReader::Handles {
 public:
  ~Handles() {
    for (TIFF* tif : handles_) {
      if (tif != nullptr) TIFFClose(tif);
    }
  }
  TIFF*& Local() { return handles_.local(); }

 private:
  tbb::enumerable_thread_specific<TIFF*> handles_{nullptr};
};

std::unique_ptr<TiffTileReader> TiffTileReader::Open(const std::filesystem::path& file,
                                                     int tile_size, int channels,
                                                     SampleType sample) {
  if (sample == SampleType::kFloat32 || (channels != 1 && channels != 3)) return nullptr;
  TIFF* tif = OpenQuietly(file);
  if (tif == nullptr) return nullptr;
  uint32_t tw = 0, th = 0, width = 0, height = 0;
  uint16_t spp = 0, bits = 0, planar = 0, photometric = 0, compression = 0, format = 0;
  uint16_t orientation = 0;
  float xpos = 0, ypos = 0;
  bool ok = TIFFIsTiled(tif) && TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) == 1 &&
            TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width) == 1 &&
            TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height) == 1 &&
            TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) == 1 &&
            TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp) == 1 &&
            TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits) == 1 &&
            TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &planar) == 1 &&
            TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric) == 1 &&
            TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression) == 1 &&
            TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &format) == 1 &&
            TIFFGetFieldDefaulted(tif, TIFFTAG_ORIENTATION, &orientation) == 1;
  ok = ok && TIFFGetField(tif, TIFFTAG_XPOSITION, &xpos) != 1 &&
       TIFFGetField(tif, TIFFTAG_YPOSITION, &ypos) != 1;
  ok = ok && static_cast<int>(tw) == tile_size && static_cast<int>(th) == tile_size &&
       spp == channels && bits == 8 * BytesPerSample(sample) && planar == PLANARCONFIG_CONTIG &&
       format == SAMPLEFORMAT_UINT && orientation == ORIENTATION_TOPLEFT;
  const bool jpeg_rgb = compression == COMPRESSION_JPEG && photometric == PHOTOMETRIC_YCBCR;
  ok = ok && (channels == 1 ? photometric == PHOTOMETRIC_MINISBLACK
                            : photometric == PHOTOMETRIC_RGB || jpeg_rgb);
  const int64_t tile_bytes = int64_t{tile_size} * tile_size * channels * BytesPerSample(sample);
  if (ok && jpeg_rgb) ok = TIFFSetField(tif, TIFFTAG_JPEGCOLORMODE, JPEGCOLORMODE_RGB) == 1;
  // With JPEGCOLORMODE_RGB libtiff counts a tile as full RGB; anything else is a layout we
  // do not know.
  ok = ok && TIFFTileSize64(tif) == static_cast<uint64_t>(tile_bytes);
  if (!ok) {
    TIFFClose(tif);
    return nullptr;
  }
  ImageInfo info;
  info.width = width;
  info.height = height;
  info.channels = channels;
  info.sample = sample;
  info.tiled = true;
  std::unique_ptr<TiffTileReader> reader(
      new TiffTileReader(file, tile_size, tile_bytes, jpeg_rgb, info));
  reader->handles_->Local() = tif;  // this thread's handle
  return reader;
}

TiffTileReader::TiffTileReader(std::filesystem::path file, int tile_size, int64_t tile_bytes,
                               bool jpeg_rgb, ImageInfo info)
    : file_(std::move(file)),
      tile_size_(tile_size),
      tile_bytes_(tile_bytes),
      jpeg_rgb_(jpeg_rgb),
      info_(info),
      handles_(std::make_unique<Handles>()) {}

TiffTileReader::~TiffTileReader() = default;

Status TiffTileReader::ReadTile(int64_t tx, int64_t ty, void* out) const {
  const std::string where =
      file_.string() + ": tile (" + std::to_string(tx) + "," + std::to_string(ty) + "): ";
  TIFF*& tif = handles_->Local();
  if (tif == nullptr) {
    tif = OpenQuietly(file_);
    if (tif == nullptr) return Status::IoError(where + "cannot open the file");
    if (jpeg_rgb_ && TIFFSetField(tif, TIFFTAG_JPEGCOLORMODE, JPEGCOLORMODE_RGB) != 1) {
      return Status::IoError(where + "cannot decode JPEG to RGB");
    }
  }
  const uint32_t index = TIFFComputeTile(tif, static_cast<uint32_t>(tx * tile_size_),
                                         static_cast<uint32_t>(ty * tile_size_), 0, 0);
  if (index >= TIFFNumberOfTiles(tif)) return Status::Internal(where + "outside the image");
  if (TIFFReadEncodedTile(tif, index, out, static_cast<tmsize_t>(tile_bytes_)) !=
      static_cast<tmsize_t>(tile_bytes_)) {
    return Status::IoError(where + "cannot decode the tile (corrupt or truncated file)");
  }
  return Status::Ok();
}

}  // namespace soffit
