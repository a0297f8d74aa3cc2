#include "io/png_codec.h"

#include <png.h>

#include <bit>
#include <string>

namespace soffit {
namespace {

struct PngState {
  std::vector<uint8_t>* out = nullptr;
  std::string error;
};

void WriteData(png_structp png, png_bytep data, size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  state->out->insert(state->out->end(), data, data + length);
}

void Flush(png_structp) {}

void Error(png_structp png, png_const_charp message) {
  auto* state = static_cast<PngState*>(png_get_error_ptr(png));
  state->error = message;
  png_longjmp(png, 1);
}

void Warning(png_structp, png_const_charp) {}

}  // namespace

Status PngEncoder::Encode(const uint8_t* pixels, int width, int height, int64_t stride,
                          int channels, int bits, std::vector<uint8_t>* out) {
  static constexpr int kColorTypes[] = {PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA,
                                        PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGB_ALPHA};
  if (channels < 1 || channels > 4 || (bits != 8 && bits != 16) || width <= 0 || height <= 0) {
    return Status::Internal("PNG encoder: unsupported tile layout");
  }
  out->clear();
  PngState state;
  state.out = out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &state, Error, Warning);
  if (png == nullptr) return Status::Internal("PNG encoder: cannot create libpng writer");
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    return Status::Internal("PNG encoder: cannot create libpng info");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return Status::Internal("PNG encoder: " + state.error);
  }
  png_set_write_fn(png, &state, WriteData, Flush);
  png_set_compression_level(png, compression_);
  // At the fastest levels, adaptive filtering costs more time than it saves bytes.
  if (compression_ <= 1) png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), bits,
               kColorTypes[channels - 1], PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  // PNG stores 16-bit samples big-endian.
  if (bits == 16 && std::endian::native == std::endian::little) png_set_swap(png);
  for (int y = 0; y < height; ++y) {
    png_write_row(png, const_cast<png_bytep>(pixels + y * stride));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return Status::Ok();
}

}  // namespace soffit
