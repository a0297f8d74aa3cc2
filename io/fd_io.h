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

}  // namespace soffit
