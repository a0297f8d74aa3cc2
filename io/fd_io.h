// Positional whole-buffer file I/O on a file descriptor: pread/pwrite until every byte is
// moved, retrying EINTR and short transfers. For the scratch and spool files (tile store, TIFF
// spool, render journal) that several threads read at their own offsets.
//
// Errors: IoError with the errno text, or "unexpected end of file" when a read runs past the
// end (a write that moves nothing reports ENOSPC). Callers add the file's name.
// Thread safety: as pread/pwrite: concurrent calls on one descriptor are fine.
#pragma once

#include <cstddef>
#include <cstdint>

#include "io/status.h"

namespace soffit {

Status PreadAll(int fd, void* data, size_t size, uint64_t offset);
Status PwriteAll(int fd, const void* data, size_t size, uint64_t offset);

// Asks the kernel to start writing a file's dirty pages to disk, without waiting, each time
// another `every` bytes have been written to it. A large output published by AtomicFile
// (fsync, then rename) would otherwise be flushed whole by that fsync, after the last byte,
// with the disk idle until then: a tenth of a second per 150 MB here, longer on slow disks.
// Advisory: where the file system cannot do it (sync_file_range fails), nothing changes.
// Thread safety: one WriteBehind per file, used by the thread that writes it.
class WriteBehind {
 public:
  explicit WriteBehind(int64_t every = int64_t{8} << 20) : every_(every) {}
  // `bytes` more were written to `fd`.
  void Wrote(int fd, int64_t bytes);

 private:
  int64_t every_;
  int64_t pending_ = 0;
};

}  // namespace soffit
