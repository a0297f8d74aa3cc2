#include "tools/crack/default_model.h"

#include <cstdlib>
#include <string>
#include <vector>

namespace soffit {

Result<std::filesystem::path> DefaultCrackModelPath() {
  namespace fs = std::filesystem;
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("SOFFIT_CRACK_MODEL"); env != nullptr && *env != 0) {
    if (!fs::exists(env)) {
      return Status::NotFound(std::string(env) + ": SOFFIT_CRACK_MODEL: model file does not exist");
    }
    return fs::path(env);
  }
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path() / ".." / "share" / "soffit" / kDefaultCrackModelName);
    candidates.push_back(exe.parent_path() / kDefaultCrackModelName);
  }
#ifdef SOFFIT_MODEL_DIR
  candidates.push_back(fs::path(SOFFIT_MODEL_DIR) / kDefaultCrackModelName);
#endif
  for (const fs::path& p : candidates) {
    if (fs::exists(p, ec)) return p;
  }
  return Status::NotFound(std::string("default crack model ") + kDefaultCrackModelName +
                          " not found (looked next to the executable and in the source tree's "
                          "models/); pass --model or set SOFFIT_CRACK_MODEL");
}

}  // namespace soffit
