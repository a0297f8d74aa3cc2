#include "io/tiff_tile_encoder.h"

#include <libdeflate.h>
#include <zstd.h>

#include <cstring>
#include <string>

#include "io/jpeg_codec.h"

namespace soffit {
namespace {

// TIFF Predictor 2: each sample minus the same channel of the pixel to its left, modulo the
// sample width. Right to left so every difference uses an original value.
template <typename T>
void DifferenceRows(T* samples, int width, int height, int channels) {
  for (int y = 0; y < height; ++y) {
    T* row = samples + static_cast<int64_t>(y) * width * channels;
    for (int64_t i = static_cast<int64_t>(width) * channels - 1; i >= channels; --i) {
      row[i] = static_cast<T>(row[i] - row[i - channels]);
    }
  }
}

}  // namespace

const char* TiffCompressionName(TiffCompression c) {
  switch (c) {
    case TiffCompression::kJpeg:
      return "jpeg";
    case TiffCompression::kDeflate:
      return "deflate";
    case TiffCompression::kZstd:
      return "zstd";
    case TiffCompression::kNone:
      return "none";
  }
  return "?";
}

struct TiffTileEncoder::Impl {
  TiffTileFormat format;
  std::unique_ptr<JpegEncoder> jpeg;
  libdeflate_compressor* deflate = nullptr;
  ZSTD_CCtx* zstd = nullptr;
};

TiffTileEncoder::TiffTileEncoder(const TiffTileFormat& format) : impl_(new Impl) {
  impl_->format = format;
  switch (format.compression) {
    case TiffCompression::kJpeg:
      impl_->jpeg = std::make_unique<JpegEncoder>(format.level, format.channels,
                                                  JpegEncoder::Stream::kAbbreviated);
      break;
    case TiffCompression::kDeflate:
      impl_->deflate = libdeflate_alloc_compressor(format.level);
      break;
    case TiffCompression::kZstd:
      impl_->zstd = ZSTD_createCCtx();
      break;
    case TiffCompression::kNone:
      break;
  }
}

TiffTileEncoder::~TiffTileEncoder() {
  if (impl_->deflate != nullptr) libdeflate_free_compressor(impl_->deflate);
  if (impl_->zstd != nullptr) ZSTD_freeCCtx(impl_->zstd);
}

Status TiffTileEncoder::Encode(uint8_t* tile, std::vector<uint8_t>* out) {
  const TiffTileFormat& f = impl_->format;
  const int ts = f.tile_size;
  const size_t n = static_cast<size_t>(f.tile_bytes());
  if (f.predictor) {
    if (f.bytes_per_sample == 1) {
      DifferenceRows(tile, ts, ts, f.channels);
    } else if (f.bytes_per_sample == 2) {
      DifferenceRows(reinterpret_cast<uint16_t*>(tile), ts, ts, f.channels);
    } else {
      return Status::Internal("TIFF tile encoder: predictor 2 needs 8- or 16-bit samples");
    }
  }
  switch (f.compression) {
    case TiffCompression::kJpeg:
      return impl_->jpeg->Encode(tile, ts, ts, static_cast<int64_t>(ts) * f.channels, out);
    case TiffCompression::kDeflate: {
      if (impl_->deflate == nullptr) return Status::Internal("deflate: cannot create compressor");
      out->resize(libdeflate_zlib_compress_bound(impl_->deflate, n));
      const size_t size =
          libdeflate_zlib_compress(impl_->deflate, tile, n, out->data(), out->size());
      if (size == 0) return Status::Internal("deflate: compression failed");
      out->resize(size);
      return Status::Ok();
    }
    case TiffCompression::kZstd: {
      if (impl_->zstd == nullptr) return Status::Internal("zstd: cannot create context");
      out->resize(ZSTD_compressBound(n));
      const size_t size =
          ZSTD_compressCCtx(impl_->zstd, out->data(), out->size(), tile, n, f.level);
      if (ZSTD_isError(size)) {
        return Status::Internal(std::string("zstd: ") + ZSTD_getErrorName(size));
      }
      out->resize(size);
      return Status::Ok();
    }
    case TiffCompression::kNone:
      out->assign(tile, tile + n);
      return Status::Ok();
  }
  return Status::Internal("TIFF tile encoder: unknown compression");
}

}  // namespace soffit
