#include "io/tiff_row_reader.h"

#include <tiffio.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "io/fd_io.h"
#include "io/tiff_open.h"

namespace soffit {

struct TiffRowReader::Handle {
  TIFF* tif = nullptr;
  std::string error;  // libtiff's first message, for the Status
  ~Handle() {
    if (tif != nullptr) TIFFClose(tif);
  }
};

TiffRowReader::~TiffRowReader() {
  if (raw_fd_ >= 0) ::close(raw_fd_);
}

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
  r->FindRawStrips(bps);
  return r;
}

void TiffRowReader::FindRawStrips(int bits_per_sample) {
  TIFF* tif = tif_->tif;
  uint16_t compression = COMPRESSION_NONE, fill = FILLORDER_MSB2LSB;
  uint32_t rps = 0;
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
  TIFFGetFieldDefaulted(tif, TIFFTAG_FILLORDER, &fill);
  TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rps);
  // Bytes as stored are bytes as libtiff returns them only without compression, bit reversal
  // (FILLORDER) or byte swapping (16-bit samples in the other byte order); anything else, and
  // any strip table that does not fit the file, is left to libtiff, which reports it.
  if (compression != COMPRESSION_NONE || fill != FILLORDER_MSB2LSB) return;
  if (bits_per_sample == 16 && TIFFIsByteSwapped(tif)) return;
  const int64_t per_strip = std::min<int64_t>(rps == 0 ? height_ : rps, height_);
  const int64_t strips = (height_ + per_strip - 1) / per_strip;
  if (static_cast<int64_t>(TIFFNumberOfStrips(tif)) != strips) return;
  const int fd = ::open(file_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    return;
  }
  std::vector<int64_t> offsets(static_cast<size_t>(strips));
  for (int64_t s = 0; s < strips; ++s) {
    const uint64_t need =
        static_cast<uint64_t>(std::min(per_strip, height_ - s * per_strip) * row_bytes_);
    const uint64_t offset = TIFFGetStrileOffset(tif, static_cast<uint32_t>(s));
    const uint64_t count = TIFFGetStrileByteCount(tif, static_cast<uint32_t>(s));
    if (offset == 0 || count < need || offset > static_cast<uint64_t>(st.st_size) ||
        need > static_cast<uint64_t>(st.st_size) - offset) {
      ::close(fd);
      return;
    }
    offsets[static_cast<size_t>(s)] = static_cast<int64_t>(offset);
  }
  raw_fd_ = fd;
  rows_per_strip_ = per_strip;
  strip_offsets_ = std::move(offsets);
  tif_.reset();  // libtiff reads nothing more: its handle (and descriptor) go
}

Status TiffRowReader::ReadRaw(int64_t y, int64_t rows, int64_t x0, int64_t width, uint8_t* out,
                              int64_t stride) const {
  const int64_t pixel = row_bytes_ / width_;
  const int64_t bytes = width * pixel;
  // Runs of rows whose bytes follow one another in the file (and in `out`): one pread each.
  // A part of the rows' columns is one pread per row.
  auto offset_of = [&](int64_t row) {
    const int64_t s = row / rows_per_strip_;
    return strip_offsets_[static_cast<size_t>(s)] + (row - s * rows_per_strip_) * row_bytes_ +
           x0 * pixel;
  };
  for (int64_t r = 0; r < rows;) {
    const int64_t start = offset_of(y + r);
    int64_t n = 1;
    while (bytes == row_bytes_ && stride == row_bytes_ && r + n < rows &&
           offset_of(y + r + n) == start + n * row_bytes_) {
      ++n;
    }
    const Status s = PreadAll(raw_fd_, out + r * stride, static_cast<size_t>(n * bytes),
                              static_cast<uint64_t>(start));
    if (!s.ok()) {
      return Status::IoError(file_.string() + ": rows " + std::to_string(y + r) + " to " +
                             std::to_string(y + r + n) + ": " + s.message());
    }
    r += n;
  }
  return Status::Ok();
}

Status TiffRowReader::Read(int64_t y, int64_t rows, uint8_t* out, int64_t stride) {
  return ReadColumns(y, rows, 0, width_, out, stride);
}

Status TiffRowReader::ReadColumns(int64_t y, int64_t rows, int64_t x0, int64_t width, uint8_t* out,
                                  int64_t stride) {
  const std::string name = file_.string();
  if (y < 0 || rows < 0 || y + rows > height_) {
    return Status::Invalid(name + ": rows " + std::to_string(y) + " + " + std::to_string(rows) +
                           " outside the image's " + std::to_string(height_));
  }
  if (x0 < 0 || width <= 0 || x0 + width > width_) {
    return Status::Invalid(name + ": columns " + std::to_string(x0) + " + " +
                           std::to_string(width) + " outside the image's " +
                           std::to_string(width_));
  }
  const int64_t pixel = row_bytes_ / width_;
  if (stride == 0) stride = width * pixel;
  if (raw_fd_ >= 0) return ReadRaw(y, rows, x0, width, out, stride);
  if (y < next_row_) SOFFIT_RETURN_IF_ERROR(Reopen());
  // libtiff decodes whole scanlines: skipped ones, and part of one, go through a row buffer
  // of our own.
  const bool whole = width == width_;
  row_.resize(static_cast<size_t>(row_bytes_));
  // libtiff reads scanlines in order: skip to `y` by reading the rows before it.
  for (; next_row_ < y; ++next_row_) {
    if (TIFFReadScanline(tif_->tif, row_.data(), static_cast<uint32_t>(next_row_), 0) < 0) {
      return Status::Invalid(name + ": row " + std::to_string(next_row_) + ": " + tif_->error);
    }
  }
  for (int64_t r = 0; r < rows; ++r, ++next_row_) {
    uint8_t* to = whole ? out + r * stride : row_.data();
    if (TIFFReadScanline(tif_->tif, to, static_cast<uint32_t>(next_row_), 0) < 0) {
      return Status::Invalid(name + ": row " + std::to_string(next_row_) + ": " + tif_->error);
    }
    if (!whole) {
      std::memcpy(out + r * stride, row_.data() + x0 * pixel, static_cast<size_t>(width * pixel));
    }
  }
  return Status::Ok();
}

}  // namespace soffit
