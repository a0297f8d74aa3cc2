#include "tools/synth/image_file_writer.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <string>

#include "io/atomic_file.h"

namespace soffit {

struct ImageFileWriter::Impl {
  std::filesystem::path path;
  AtomicFile file;
  std::unique_ptr<OIIO::ImageOutput> out;
  int height = 0;
  bool closed = false;

  explicit Impl(const std::filesystem::path& p) : path(p), file(p) {}
};

ImageFileWriter::ImageFileWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ImageFileWriter::~ImageFileWriter() {
  if (impl_ && impl_->out && !impl_->closed) impl_->out->close();
}

Result<std::unique_ptr<ImageFileWriter>> ImageFileWriter::Open(const std::filesystem::path& path,
                                                               int width, int height, int channels,
                                                               int jpeg_quality) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const bool jpeg = ext == ".jpg" || ext == ".jpeg";
  if (!jpeg && ext != ".png") {
    return Status::Invalid(path.string() + ": unsupported image extension (use .jpg or .png)");
  }
  auto impl = std::make_unique<Impl>(path);
  // The plugin is chosen by format name: the temporary file's name has no image extension.
  impl->out = OIIO::ImageOutput::create(jpeg ? "jpeg" : "png");
  if (!impl->out) {
    return Status::Internal(path.string() + ": OpenImageIO has no " + (jpeg ? "JPEG" : "PNG") +
                            " writer: " + OIIO::geterror());
  }
  OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
  if (jpeg) spec.attribute("Compression", "jpeg:" + std::to_string(jpeg_quality));
  if (!impl->out->open(impl->file.temp_path().string(), spec)) {
    return Status::IoError(path.string() + ": cannot create: " + impl->out->geterror());
  }
  impl->height = height;
  return std::unique_ptr<ImageFileWriter>(new ImageFileWriter(std::move(impl)));
}

Status ImageFileWriter::WriteRow(int y, const uint8_t* row) {
  if (!impl_->out->write_scanline(y, 0, OIIO::TypeDesc::UINT8, row)) {
    return Status::IoError(impl_->path.string() + ": write failed: " + impl_->out->geterror());
  }
  return Status::Ok();
}

Status ImageFileWriter::Commit() {
  impl_->closed = true;
  if (!impl_->out->close()) {
    return Status::IoError(impl_->path.string() + ": write failed: " + impl_->out->geterror());
  }
  return impl_->file.Commit();
}

Result<Raster8> ReadImageFile(const std::filesystem::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) return Status::IoError(path.string() + ": cannot read: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  Raster8 r(spec.width, spec.height, spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, r.pixels.data())) {
    return Status::IoError(path.string() + ": cannot decode: " + in->geterror());
  }
  in->close();
  return r;
}

}  // namespace soffit
