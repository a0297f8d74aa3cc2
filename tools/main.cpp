#include <malloc.h>

#include <algorithm>
#include <cstdlib>
#include <thread>

#include "tools/cli.h"

// soffit-cli: the command line, run by `soffit` (tools/launcher.cpp), which asks for
// transparent huge pages for malloc's large blocks (glibc.malloc.hugetlb=1) before this file and
// its libraries are loaded.
int main(int argc, char** argv) {
  // glibc's malloc, set before any thread allocates (docs/mosaic.md, "Memory"). glibc's own
  // tunables, when the user sets them, win (it is how these were measured).
  //
  // Buffers above 4 MiB (decoded frames, image pyramids: tens of megabytes, allocated and freed
  // by TBB workers) get mappings of their own, returned to the system when freed. The default
  // threshold rises to 32 MiB after the first large free, after which such buffers stay in the
  // heap; a fixed threshold also turns that adjustment off. Not lower: at 1 MiB every
  // OpenImageIO cache tile of a 3000-pixel-wide JPEG (a 256-row band, 2.3 MB) and OpenCV's
  // per-pair images were mapped, faulted in page by page and unmapped again, a fifth of the
  // demo render's CPU in the kernel.
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") == nullptr) mallopt(M_MMAP_THRESHOLD, 4 << 20);
  // One heap per four cores rather than glibc's up to eight per core: a block freed on another
  // thread than the one that allocated it goes back to its own heap's free lists, so with a
  // heap per thread each keeps its own freed bands, and together they keep more than the
  // caches hold. With one heap per four cores they are reused by whichever thread asks next.
  if (std::getenv("MALLOC_ARENA_MAX") == nullptr) {
    mallopt(M_ARENA_MAX, std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / 4));
  }
  return soffit::RunCli(argc, argv, SOFFIT_VERSION);
}
