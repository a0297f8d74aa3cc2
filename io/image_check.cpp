#include "io/image_check.h"

#include <algorithm>
#include <fstream>
#include <optional>

#include <tbb/parallel_for.h>

#include "io/codecs.h"

namespace soffit {

Result<BadImagePolicy> ParseBadImagePolicy(const std::string& text) {
  if (text == "fail") return BadImagePolicy::kFail;
  if (text == "skip") return BadImagePolicy::kSkip;
  return Status::Invalid("--on-bad-image: expected fail or skip, got \"" + text + "\"");
}

namespace {

// libjpeg (and so OpenImageIO) decodes a cut-short JPEG without an error, filling the missing
// rows with grey, so a truncated file must be caught here. Every complete JPEG ends with the
// EOI marker FF D9; some cameras append a trailer after it, so the last 4 KiB are searched.
// Inside entropy-coded data FF is always stuffed (FF 00) or a restart marker (FF D0..D7), so a
// cut file only holds FF D9 there by the rarest chance.
bool EndsWithJpegEoi(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary | std::ios::ate);
  if (!in) return false;
  const std::streamoff size = in.tellg();
  const std::streamoff n = std::min<std::streamoff>(size, 4096);
  std::string tail(static_cast<size_t>(n), '\0');
  in.seekg(size - n);
  if (!in.read(tail.data(), n)) return false;
  for (size_t i = tail.size(); i-- > 1;) {
    if (static_cast<unsigned char>(tail[i - 1]) == 0xFF &&
        static_cast<unsigned char>(tail[i]) == 0xD9) {
      return true;
    }
  }
  return false;
}

}  // namespace

Result<std::pair<int, int>> ReadImageSize(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) {
    return Status::NotFound(file.string() + ": image file does not exist");
  }
  if (!std::filesystem::is_regular_file(file, ec)) {
    return Status::Invalid(file.string() + ": not a regular file");
  }
  Result<const CodecTable*> codecs = Codecs();
  if (!codecs.ok()) return codecs.status();
  Result<ImageHeader> header = (*codecs)->read_header(file);
  if (!header.ok()) return header.status();
  const std::pair<int, int> size{header->width, header->height};
  const bool jpeg = header->format == "jpeg";
  if (jpeg && !EndsWithJpegEoi(file)) {
    return Status::Invalid(file.string() +
                           ": truncated JPEG (no end-of-image marker; the file was cut short)");
  }
  return size;
}

Result<ImageCheckReport> CheckSurveyImages(Survey* survey, BadImagePolicy policy) {
  const std::string manifest = survey->manifest.string();
  const size_t n = survey->images.size();
  std::vector<std::optional<std::string>> faults(n);
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    const SurveyImage& im = survey->images[i];
    const std::string where = manifest + ": images[" + std::to_string(i) + "].path: ";
    Result<std::pair<int, int>> size = ReadImageSize(im.file);
    if (!size.ok()) {
      faults[i] = where + size.status().message();
      return;
    }
    const Camera& cam = survey->cameras[im.camera];
    if (size->first != cam.width || size->second != cam.height) {
      faults[i] = where + im.path + " is " + std::to_string(size->first) + "x" +
                  std::to_string(size->second) + " but camera \"" + cam.id + "\" is " +
                  std::to_string(cam.width) + "x" + std::to_string(cam.height);
    }
  });

  ImageCheckReport report;
  report.checked = static_cast<int>(n);
  std::vector<SurveyImage> kept;
  for (size_t i = 0; i < n; ++i) {
    if (!faults[i]) {
      kept.push_back(std::move(survey->images[i]));
      continue;
    }
    if (policy == BadImagePolicy::kFail) {
      return Status::Invalid(*faults[i] + " (use --on-bad-image=skip to leave it out)");
    }
    report.skipped.push_back({survey->images[i].path, *faults[i]});
  }
  if (kept.empty()) return Status::Invalid(manifest + ": images: no readable image left");
  survey->images = std::move(kept);
  return report;
}

}  // namespace soffit
