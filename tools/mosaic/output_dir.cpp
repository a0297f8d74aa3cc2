#include "tools/mosaic/output_dir.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <system_error>

namespace soffit {

namespace fs = std::filesystem;

Result<std::unique_ptr<OutputDirLock>> OutputDirLock::Acquire(const fs::path& dir) {
  const fs::path path = dir / ".soffit.lock";
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    return Status::IoError(dir.string() + ": cannot create the lock file .soffit.lock: " +
                           std::strerror(errno));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    ::close(fd);
    if (e == EWOULDBLOCK) {
      return Status::IoError(dir.string() +
                             ": another soffit mosaic is writing this folder; wait for it or "
                             "choose another -o");
    }
    return Status::IoError(dir.string() + ": cannot lock .soffit.lock: " + std::strerror(e));
  }
  return std::unique_ptr<OutputDirLock>(new OutputDirLock(fd));
}

OutputDirLock::~OutputDirLock() {
  if (fd_ >= 0) ::close(fd_);  // closing drops the flock
}

std::vector<fs::path> RemoveStaleTemporaries(const std::vector<fs::path>& dirs) {
  std::vector<fs::path> removed;
  for (const fs::path& dir : dirs) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;
    std::vector<fs::path> stale;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.find(".tmp-") != std::string::npos || name.rfind("soffit-tiles-", 0) == 0) {
        stale.push_back(entry.path());
      }
    }
    for (const fs::path& p : stale) {
      if (fs::remove_all(p, ec) > 0 && !ec) removed.push_back(p);
    }
  }
  return removed;
}

}  // namespace soffit
