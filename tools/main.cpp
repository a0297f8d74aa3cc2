#include <malloc.h>

#include <cstdlib>

#include "tools/cli.h"

int main(int argc, char** argv) {
  // Large buffers (decoded frames, image pyramids, blend regions: megabytes each, allocated
  // and freed by TBB workers) go to their own mappings, returned to the system when freed.
  // glibc's default threshold rises to 32 MiB after the first large free, after which such
  // buffers land in per-thread arenas, whose freed pages can stay resident. A fixed threshold
  // also turns that adjustment off (docs/mosaic.md, "Memory"). Measured on the demo survey's
  // first 150 s of `soffit align`: 596 MB peak RSS against 603 MB without, so this bounds a
  // risk more than it saves today.
  // glibc's own tunable, when the user sets it, wins (it is how the threshold is measured).
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") == nullptr) mallopt(M_MMAP_THRESHOLD, 1 << 20);
  return soffit::RunCli(argc, argv, SOFFIT_VERSION);
}
