#include "io/codecs.h"

#include <dlfcn.h>

#include <string>
#include <system_error>
#include <vector>

namespace soffit {
namespace {

constexpr const char* kModuleName = "libsoffit_codecs.so";
constexpr const char* kEntryPoint = "soffit_codec_table";

// Beside the running executable first (an installed or copied soffit takes its module along),
// then where this build wrote it (tests run from their own folders).
Result<const CodecTable*> Load() {
  std::vector<std::filesystem::path> tried;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back(exe.parent_path() / kModuleName);
#ifdef SOFFIT_CODECS_MODULE
  tried.emplace_back(SOFFIT_CODECS_MODULE);
#endif
  std::string why;
  for (const std::filesystem::path& path : tried) {
    if (!std::filesystem::exists(path, ec)) continue;
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* e = ::dlerror();
      why = e != nullptr ? e : "dlopen failed";
      continue;
    }
    using Entry = const CodecTable* (*)();
    auto entry = reinterpret_cast<Entry>(::dlsym(handle, kEntryPoint));
    const CodecTable* table = entry != nullptr ? entry() : nullptr;
    if (table == nullptr || table->abi_version != kCodecAbiVersion) {
      return Status::Internal(path.string() + ": not this build's codec module (rebuild soffit)");
    }
    return table;  // never unloaded: its objects may live until exit
  }
  std::string where;
  for (const std::filesystem::path& path : tried) {
    where += (where.empty() ? "" : ", ") + path.string();
  }
  return Status::Internal(std::string(kModuleName) + ": cannot load the image codec module (" +
                          (why.empty() ? "looked for " + where : why) + ")");
}

}  // namespace

Result<const CodecTable*> Codecs() {
  static const Result<const CodecTable*> table = Load();
  return table;
}

}  // namespace soffit
