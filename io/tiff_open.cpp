#include "io/tiff_open.h"

#include <cstdarg>
#include <cstdio>

namespace soffit {
namespace {

int KeepFirstMessage(TIFF*, void* user, const char*, const char* fmt, va_list ap) {
  auto* message = static_cast<std::string*>(user);
  if (message != nullptr && message->empty()) {
    char buf[512];
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    *message = buf;
  }
  return 1;
}

int Ignore(TIFF*, void*, const char*, const char*, va_list) { return 1; }

}  // namespace

TIFF* OpenTiffQuietly(const std::filesystem::path& file, const char* mode,
                      std::string* first_error) {
  TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(options, &KeepFirstMessage, first_error);
  TIFFOpenOptionsSetWarningHandlerExtR(options, &Ignore, nullptr);
  TIFF* tif = TIFFOpenExt(file.c_str(), mode, options);
  TIFFOpenOptionsFree(options);
  return tif;
}

}  // namespace soffit
