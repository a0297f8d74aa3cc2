#include "io/fd_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace soffit {

Status PreadAll(int fd, void* data, size_t size, uint64_t offset) {
  auto* p = static_cast<char*>(data);
  while (size > 0) {
    const ssize_t n = ::pread(fd, p, size, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return Status::IoError(std::strerror(errno));
    if (n == 0) return Status::IoError("unexpected end of file");
    p += n;
    size -= static_cast<size_t>(n);
    offset += static_cast<uint64_t>(n);
  }
  return Status::Ok();
}

Status PwriteAll(int fd, const void* data, size_t size, uint64_t offset) {
  const auto* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::pwrite(fd, p, size, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return Status::IoError(std::strerror(n < 0 ? errno : ENOSPC));
    p += n;
    size -= static_cast<size_t>(n);
    offset += static_cast<uint64_t>(n);
  }
  return Status::Ok();
}

Status WriteBehind::Wrote(int fd, int64_t bytes) {
  unstarted_ += bytes;
  unsynced_ += bytes;
  if (sync_every_ > 0 && unsynced_ >= sync_every_) {
    unsynced_ = 0;
    unstarted_ = 0;
    if (::fdatasync(fd) != 0) {
      return Status::IoError(std::string("fdatasync failed: ") + std::strerror(errno));
    }
    return Status::Ok();
  }
  if (unstarted_ < start_every_) return Status::Ok();
  unstarted_ = 0;
  // Offset 0, length 0: every dirty page of the file not already being written. Pages in
  // flight are skipped, so asking again costs little; the result is ignored (advisory).
  (void)::sync_file_range(fd, 0, 0, SYNC_FILE_RANGE_WRITE);
  return Status::Ok();
}

}  // namespace soffit
