// Ownership of a `soffit mosaic` output folder for the length of a run.
//
// OutputDirLock takes an exclusive flock(2) on OUTDIR/.soffit.lock: a second mosaic into the
// same folder fails at once with one line instead of interleaving its files with the first's.
// The kernel drops the lock when the process dies, kill -9 included, so a crashed run never
// leaves the folder locked.
//
// Holding the lock, RemoveStaleTemporaries deletes what an interrupted run left behind: files
// and folders written under temporary names (AtomicFile's and the pyramid writers'
// "NAME.tmp-PID-N") and tile-store scratch folders ("soffit-tiles-PID-N"), in OUTDIR and its
// cracks/ folder. Nothing under a final name is touched; those are what checkpoints.json
// vouches for or not.
//
// Thread safety: one lock object per process and folder; not copyable.
#pragma once

#include <filesystem>
#include <memory>
#include <vector>

#include "io/status.h"

namespace soffit {

class OutputDirLock {
 public:
  // An IoError naming the folder when another process holds it or it cannot be locked.
  static Result<std::unique_ptr<OutputDirLock>> Acquire(const std::filesystem::path& dir);
  ~OutputDirLock();
  OutputDirLock(const OutputDirLock&) = delete;
  OutputDirLock& operator=(const OutputDirLock&) = delete;

 private:
  explicit OutputDirLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

// Removes the stale temporaries described above from `dirs`; returns what it removed.
std::vector<std::filesystem::path> RemoveStaleTemporaries(
    const std::vector<std::filesystem::path>& dirs);

}  // namespace soffit
