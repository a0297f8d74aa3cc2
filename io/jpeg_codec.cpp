#include "io/jpeg_codec.h"

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <string>

// jpeglib.h needs size_t and FILE declared first.
#include <jpeglib.h>

namespace soffit {
namespace {

// libjpeg reports fatal errors through error_exit, which must not return: jump back to the
// call that started the work, carrying the formatted message.
struct ErrorManager {
  jpeg_error_mgr pub;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void ErrorExit(j_common_ptr cinfo) {
  auto* err = reinterpret_cast<ErrorManager*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, err->message);
  std::longjmp(err->jump, 1);
}

// Warnings would go to stderr; a library stays quiet (fatal errors still come back as Status).
void OutputMessage(j_common_ptr) {}

// A destination that appends to a std::vector, so one buffer is reused across tiles.
struct VectorDestination {
  jpeg_destination_mgr pub;
  std::vector<uint8_t>* out = nullptr;
};

void InitDestination(j_compress_ptr cinfo) {
  auto* dest = reinterpret_cast<VectorDestination*>(cinfo->dest);
  if (dest->out->size() < 16384) dest->out->resize(16384);
  dest->pub.next_output_byte = dest->out->data();
  dest->pub.free_in_buffer = dest->out->size();
}

boolean EmptyOutputBuffer(j_compress_ptr cinfo) {
  // Called when the whole buffer is full (free_in_buffer is meaningless here): double it.
  auto* dest = reinterpret_cast<VectorDestination*>(cinfo->dest);
  const size_t used = dest->out->size();
  dest->out->resize(used * 2);
  dest->pub.next_output_byte = dest->out->data() + used;
  dest->pub.free_in_buffer = dest->out->size() - used;
  return TRUE;
}

void TermDestination(j_compress_ptr cinfo) {
  auto* dest = reinterpret_cast<VectorDestination*>(cinfo->dest);
  dest->out->resize(dest->out->size() - dest->pub.free_in_buffer);
}

}  // namespace

struct JpegEncoder::Impl {
  jpeg_compress_struct cinfo;
  ErrorManager err;
  VectorDestination dest;
  Stream stream = Stream::kInterchange;
  bool created = false;
  std::vector<JSAMPROW> rows;
  std::string setup_error;

  // Creates the compressor and sets the parameters every stream of this kind shares. Returns
  // false (message in err.message) on a libjpeg failure.
  bool SetUp(int quality, int channels);
};

bool JpegEncoder::Impl::SetUp(int quality, int channels) {
  Impl& s = *this;
  s.cinfo.err = jpeg_std_error(&s.err.pub);
  s.err.pub.error_exit = ErrorExit;
  s.err.pub.output_message = OutputMessage;
  if (setjmp(s.err.jump)) return false;
  jpeg_create_compress(&s.cinfo);
  s.created = true;
  s.dest.pub.init_destination = InitDestination;
  s.dest.pub.empty_output_buffer = EmptyOutputBuffer;
  s.dest.pub.term_destination = TermDestination;
  s.cinfo.dest = &s.dest.pub;
  s.cinfo.input_components = channels;
  s.cinfo.in_color_space = channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  // Defaults: YCbCr with 2x2 luma sampling (4:2:0) for RGB, standard Huffman tables.
  jpeg_set_defaults(&s.cinfo);
  jpeg_set_quality(&s.cinfo, quality, TRUE);
  s.cinfo.dct_method = JDCT_ISLOW;
  s.cinfo.optimize_coding = FALSE;  // abbreviated streams must share the standard tables
  return true;
}

JpegEncoder::JpegEncoder(int quality, int channels, Stream stream) : impl_(new Impl) {
  impl_->stream = stream;
  if (!impl_->SetUp(quality, channels)) impl_->setup_error = impl_->err.message;
  if (stream == Stream::kAbbreviated) {
    // JPEG-in-TIFF streams carry no JFIF APP0 (TIFF's own tags describe the image).
    impl_->cinfo.write_JFIF_header = FALSE;
    impl_->cinfo.write_Adobe_marker = FALSE;
  }
}

JpegEncoder::~JpegEncoder() {
  if (impl_->created) jpeg_destroy_compress(&impl_->cinfo);
}

Status JpegEncoder::Encode(const uint8_t* pixels, int width, int height, int64_t stride,
                           std::vector<uint8_t>* out) {
  Impl& s = *impl_;
  if (!s.setup_error.empty()) return Status::Internal("JPEG encoder setup: " + s.setup_error);
  if (width <= 0 || height <= 0 || width > JPEG_MAX_DIMENSION || height > JPEG_MAX_DIMENSION) {
    return Status::Internal("JPEG encoder: bad tile size " + std::to_string(width) + "x" +
                            std::to_string(height));
  }
  s.rows.resize(static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) {
    s.rows[static_cast<size_t>(y)] = const_cast<JSAMPROW>(pixels + y * stride);
  }
  s.dest.out = out;
  if (setjmp(s.err.jump)) {
    jpeg_abort_compress(&s.cinfo);
    return Status::Internal(std::string("JPEG encoder: ") + s.err.message);
  }
  s.cinfo.image_width = static_cast<JDIMENSION>(width);
  s.cinfo.image_height = static_cast<JDIMENSION>(height);
  if (s.stream == Stream::kAbbreviated) {
    jpeg_suppress_tables(&s.cinfo, TRUE);
    jpeg_start_compress(&s.cinfo, FALSE);
  } else {
    jpeg_start_compress(&s.cinfo, TRUE);
  }
  while (s.cinfo.next_scanline < s.cinfo.image_height) {
    jpeg_write_scanlines(&s.cinfo, s.rows.data() + s.cinfo.next_scanline,
                         s.cinfo.image_height - s.cinfo.next_scanline);
  }
  jpeg_finish_compress(&s.cinfo);
  return Status::Ok();
}

Result<std::vector<uint8_t>> JpegEncoder::TablesStream(int quality, int channels) {
  JpegEncoder encoder(quality, channels, Stream::kAbbreviated);
  Impl& s = *encoder.impl_;
  if (!s.setup_error.empty()) return Status::Internal("JPEG encoder setup: " + s.setup_error);
  std::vector<uint8_t> tables;
  s.dest.out = &tables;
  if (setjmp(s.err.jump)) {
    jpeg_abort_compress(&s.cinfo);
    return Status::Internal(std::string("JPEG tables: ") + s.err.message);
  }
  jpeg_write_tables(&s.cinfo);
  return tables;
}

}  // namespace soffit
