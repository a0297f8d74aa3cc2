#include "tools/synth/image_file_writer.h"

#include <algorithm>
#include <cctype>
#include <string>

#include "io/atomic_file.h"
#include "io/codecs.h"

namespace soffit {

struct ImageFileWriter::Impl {
  std::filesystem::path path;
  AtomicFile file;
  std::unique_ptr<ScanlineEncoder> out;

  explicit Impl(const std::filesystem::path& p) : path(p), file(p) {}
};

ImageFileWriter::ImageFileWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ImageFileWriter::~ImageFileWriter() = default;  // the encoder closes itself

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
  Result<const CodecTable*> codecs = Codecs();
  if (!codecs.ok()) return codecs.status();
  Result<std::unique_ptr<ScanlineEncoder>> out = (*codecs)->create_encoder(
      impl->file.temp_path(), jpeg ? "jpeg" : "png", width, height, channels, jpeg_quality);
  if (!out.ok()) return Status(out.status().code(), path.string() + ": " + out.status().message());
  impl->out = std::move(out).value();
  return std::unique_ptr<ImageFileWriter>(new ImageFileWriter(std::move(impl)));
}

Status ImageFileWriter::WriteRow(int y, const uint8_t* row) {
  Status s = impl_->out->WriteRow(y, row);
  if (!s.ok()) return Status(s.code(), impl_->path.string() + ": " + s.message());
  return Status::Ok();
}

Status ImageFileWriter::Commit() {
  Status s = impl_->out->Close();
  if (!s.ok()) return Status(s.code(), impl_->path.string() + ": " + s.message());
  return impl_->file.Commit();
}

Result<Raster8> ReadImageFile(const std::filesystem::path& path) {
  Result<const CodecTable*> codecs = Codecs();
  if (!codecs.ok()) return codecs.status();
  Result<Pixels8> p = (*codecs)->read_pixels8(path);
  if (!p.ok()) return p.status();
  Raster8 r(p->width, p->height, p->channels);
  r.pixels = std::move(p->data);
  return r;
}

}  // namespace soffit
