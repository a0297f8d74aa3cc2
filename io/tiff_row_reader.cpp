#include "io/tiff_row_reader.h"

#include <tiffio.h>

#include <string>

#include "io/tiff_open.h"

namespace soffit {

struct TiffRowReader::Handle {
  TIFF* tif = nullptr;
  std::string error;  // libtiff's first message, for the Status
  ~Handle() {
    if (tif != nullptr) TIFFClose(tif);
  }
};

TiffRowReader::~TiffRowReader() = default;

Status TiffRowReader::Reopen() {
  const std::string name = file_.string();
  tif_ = std::make_unique<Handle>();
  // "m": no memory mapping, so the pages read do not stay in the process (RSS) while the
  // reader is open; each strip is read into libtiff's buffer instead.
  tif_->tif = OpenTiffQuietly(file_, "rm", &tif_->error);
  if (tif_->tif == nullptr) {
    return Status::Invalid(name + ": not a readable TIFF" +
                           (tif_->error.empty() ? std::string() : " (" + tif_->error + ")"));
  }
  next_row_ = 0;
  return Status::Ok();
}

Result<std::unique_ptr<TiffRowReader>> TiffRowReader::Open(const std::filesystem::path& file) {
  std::unique_ptr<TiffRowReader> r(new TiffRowReader());
  r->file_ = file;
  SOFFIT_RETURN_IF_ERROR(r->Reopen());
  TIFF* tif = r->tif_->tif;
  const std::string name = file.string();
  uint32_t w = 0, h = 0;
  uint16_t spp = 1, bps = 8, planar = PLANARCONFIG_CONTIG;
  TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &w);
  TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &h);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &planar);
  if (TIFFIsTiled(tif)) return Status::Invalid(name + ": TILEWIDTH: tiled, not read by rows");
  if (planar != PLANARCONFIG_CONTIG) {
    return Status::Invalid(name + ": PLANARCONFIG: separate planes, not read by rows");
  }
  if (bps != 8 && bps != 16) {
    return Status::Invalid(name + ": BITSPERSAMPLE: " + std::to_string(bps) + " bits");
  }
  if (w == 0 || h == 0) return Status::Invalid(name + ": IMAGEWIDTH: empty image");
  r->width_ = w;
  r->height_ = h;
  r->row_bytes_ = int64_t{w} * spp * (bps / 8);
  if (static_cast<int64_t>(TIFFScanlineSize64(tif)) != r->row_bytes_) {
    return Status::Invalid(name + ": SAMPLESPERPIXEL: rows are not " +
                           std::to_string(r->row_bytes_) + " bytes");
  }
  return r;
}

Status TiffRowReader::Read(int64_t y, int64_t rows, uint8_t* out, int64_t stride) {
  const std::string name = file_.string();
  if (y < 0 || rows < 0 || y + rows > height_) {
    return Status::Invalid(name + ": rows " + std::to_string(y) + " + " + std::to_string(rows) +
                           " outside the image's " + std::to_string(height_));
  }
  if (stride == 0) stride = row_bytes_;
  if (y < next_row_) SOFFIT_RETURN_IF_ERROR(Reopen());
  // libtiff reads scanlines in order: skip to `y` by reading the rows before it.
  for (; next_row_ < y; ++next_row_) {
    if (TIFFReadScanline(tif_->tif, out, static_cast<uint32_t>(next_row_), 0) < 0) {
      return Status::Invalid(name + ": row " + std::to_string(next_row_) + ": " + tif_->error);
    }
  }
  for (int64_t r = 0; r < rows; ++r, ++next_row_) {
    if (TIFFReadScanline(tif_->tif, out + r * stride, static_cast<uint32_t>(next_row_), 0) < 0) {
      return Status::Invalid(name + ": row " + std::to_string(next_row_) + ": " + tif_->error);
    }
  }
  return Status::Ok();
}

}  // namespace soffit
