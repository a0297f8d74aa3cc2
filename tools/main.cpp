#include <malloc.h>

#include "tools/cli.h"

int main(int argc, char** argv) {
  // Large buffers (decoded frames, image pyramids, blend regions: megabytes each, allocated
  // and freed by TBB workers) go to their own mappings, returned to the system when freed.
  // glibc's default threshold rises to 32 MiB after the first large free, after which such
  // buffers land in per-thread 64 MiB arenas that fragmentation keeps resident: the
  // matcher's peak RSS then exceeded its live bytes by three arenas (see docs/mosaic.md,
  // "Memory"). A fixed threshold also turns the adjustment off.
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
  return soffit::RunCli(argc, argv, SOFFIT_VERSION);
}
