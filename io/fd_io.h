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

// Hands a file's pages to the disk while it is still being written, so that the fsync before
// AtomicFile's rename waits for the last few megabytes, not the whole file.
// - Every `start_every` bytes: sync_file_range, which starts writing the dirty pages without
//   waiting. Advisory: where the file system cannot do it, nothing changes.
// - Every `sync_every` bytes: fdatasync, which waits. sync_file_range sends no cache flush, and
//   where the disk has a write cache of its own (a virtual disk whose host caches, a drive's
//   cache) the final fsync's flush still had all of it to write: on this project's VMs 0.055 s
//   per 150 MB after every page had been started, 0.014 s with an fdatasync every 32 MB (the
//   syncs themselves overlap the producer's work, on the writing thread). 0 turns it off.
// Errors: fdatasync's, returned by Wrote (callers add the file's name). Linux reports a
// write-back error to one sync only, so it must not be dropped here for a later fsync to find.
// Thread safety: one WriteBehind per file, used by the thread that writes it.
class WriteBehind {
 public:
  explicit WriteBehind(int64_t start_every = int64_t{8} << 20,
                       int64_t sync_every = int64_t{32} << 20)
      : start_every_(start_every), sync_every_(sync_every) {}
  // `bytes` more were written to `fd`.
  Status Wrote(int fd, int64_t bytes);

 private:
  int64_t start_every_;
  int64_t sync_every_;
  int64_t unstarted_ = 0;
  int64_t unsynced_ = 0;
};

}  // namespace soffit
