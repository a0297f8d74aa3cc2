#include "engine/check.h"

#include <filesystem>

namespace soffit::internal {

void CheckFailed(const char* file, int line, const char* condition, const std::string& message,
                 bool input_error) {
  if (input_error) throw StatusError(Status::Invalid(message));
  std::ostringstream ss;
  ss << "internal error: " << message << " (check `" << condition << "` failed at "
     << std::filesystem::path(file).filename().string() << ":" << line << ")";
  throw StatusError(Status::Internal(ss.str()));
}

}  // namespace soffit::internal
