#include "tools/crack/labelled_images.h"

#include <algorithm>
#include <map>
#include <set>

#include "tools/synth/image_file_writer.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  static const std::set<std::string> kExt = {".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp"};
  return kExt.count(ext) > 0;
}

Result<std::map<std::string, fs::path>> ListImages(const fs::path& dir, const std::string& flag) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return Status::NotFound(dir.string() + ": " + flag + ": not a folder");
  }
  std::map<std::string, fs::path> out;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file() && IsImageFile(e.path())) out[e.path().stem().string()] = e.path();
  }
  if (ec) return Status::IoError(dir.string() + ": cannot list: " + ec.message());
  return out;
}

}  // namespace

Result<LabelledFolder> FindLabelledImages(const fs::path& images, const fs::path& masks) {
  Result<std::map<std::string, fs::path>> im = ListImages(images, "--images");
  if (!im.ok()) return im.status();
  Result<std::map<std::string, fs::path>> mk = ListImages(masks, "--masks");
  if (!mk.ok()) return mk.status();
  LabelledFolder folder;
  for (const auto& [stem, path] : *im) {
    auto it = mk->find(stem);
    if (it == mk->end()) {
      ++folder.unlabelled;
      continue;
    }
    folder.images.push_back({stem, path, it->second});
  }
  if (folder.images.empty()) {
    return Status::Invalid(images.string() + ": no image has a mask of the same name in " +
                           masks.string());
  }
  return folder;
}

Result<FoldSelection> ParseFold(const std::string& text, const std::string& flag, bool exclude) {
  FoldSelection f;
  f.exclude = exclude;
  if (text.empty()) return f;
  const size_t slash = text.find('/');
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    f.index = std::stoi(text.substr(0, slash));
    f.count = std::stoi(text.substr(slash + 1));
  } catch (const std::exception&) {
    return Status::Invalid(flag + ": '" + text + "' is not of the form i/N");
  }
  if (f.count < 2 || f.index < 0 || f.index >= f.count) {
    return Status::Invalid(flag + ": '" + text + "' needs N >= 2 and 0 <= i < N");
  }
  return f;
}

std::vector<LabelledImage> SelectFold(const std::vector<LabelledImage>& images,
                                      const FoldSelection& fold) {
  if (fold.index < 0) return images;
  std::vector<LabelledImage> out;
  for (size_t i = 0; i < images.size(); ++i) {
    const bool in = static_cast<int>(i % fold.count) == fold.index;
    if (in != fold.exclude) out.push_back(images[i]);
  }
  return out;
}

Result<GreyImage8> ReadGreyImage(const fs::path& path) {
  Result<Raster8> r = ReadImageFile(path);
  if (!r.ok()) return r.status();
  GreyImage8 g;
  g.width = r->width;
  g.height = r->height;
  g.pixels.resize(static_cast<size_t>(g.width) * g.height);
  for (int y = 0; y < g.height; ++y) {
    for (int x = 0; x < g.width; ++x) {
      uint8_t v;
      if (r->channels >= 3) {
        const double l = 0.299 * r->at(x, y, 0) + 0.587 * r->at(x, y, 1) + 0.114 * r->at(x, y, 2);
        v = static_cast<uint8_t>(std::clamp(l + 0.5, 0.0, 255.0));
      } else {
        v = r->at(x, y, 0);
      }
      g.pixels[static_cast<size_t>(y) * g.width + x] = v;
    }
  }
  return g;
}

Result<GreyImage8> ReadMaskImage(const fs::path& path, int width, int height) {
  Result<Raster8> r = ReadImageFile(path);
  if (!r.ok()) return r.status();
  if (r->width != width || r->height != height) {
    return Status::Invalid(path.string() + ": mask is " + std::to_string(r->width) + "x" +
                           std::to_string(r->height) + ", its image " + std::to_string(width) +
                           "x" + std::to_string(height));
  }
  GreyImage8 g;
  g.width = width;
  g.height = height;
  g.pixels.resize(static_cast<size_t>(width) * height);
  uint8_t max_value = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) max_value = std::max(max_value, r->at(x, y, 0));
  }
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const uint8_t v = r->at(x, y, 0);
      g.pixels[static_cast<size_t>(y) * width + x] = v == 0                          ? 0
                                                     : (max_value < 255 || v == 255) ? 255
                                                                                     : 128;
    }
  }
  return g;
}

Status WriteGreyImage(const fs::path& path, const GreyImage8& image) {
  Result<std::unique_ptr<ImageFileWriter>> w =
      ImageFileWriter::Open(path, image.width, image.height, 1);
  if (!w.ok()) return w.status();
  for (int y = 0; y < image.height; ++y) {
    SOFFIT_RETURN_IF_ERROR(
        (*w)->WriteRow(y, image.pixels.data() + static_cast<size_t>(y) * image.width));
  }
  return (*w)->Commit();
}

}  // namespace soffit
