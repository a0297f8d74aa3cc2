#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

#include "tools/cli.h"

namespace {

// Transparent huge pages for malloc's large blocks (docs/mosaic.md, "Memory"). Where the
// kernel gives them only to memory that asks (THP "madvise", Debian's default), glibc's
// malloc asks only when the glibc.malloc.hugetlb tunable says so, and the dynamic loader
// reads tunables from the environment before main(). So soffit runs itself again, once, with
// the tunable added. Each 2 MiB page then costs one fault instead of 512: on the demo preset
// the alignment's minor faults fall from 4.1 to 1.2 million (79.5 s instead of 101.8), the
// render's from 2.5 to 1.65 million (65.9 s instead of 68.0, 8 MiB more resident), and the
// blend's on bench/blend's sets from 35,000 to 6,000. Not done when the user set the tunable
// (hugetlb=0 turns this off), under an LD_PRELOAD interposer (valgrind, heaptrack: the second
// image would lose them), or when the kernel gives huge pages to every mapping or none.
void RerunWithHugePages(char** argv) {
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables != nullptr && std::strstr(tunables, "glibc.malloc.hugetlb") != nullptr) return;
  // A copy: setenv may invalidate what getenv returned.
  const bool had_tunables = tunables != nullptr;
  const std::string old_tunables = had_tunables ? tunables : "";
  if (std::getenv("SOFFIT_RERUN") != nullptr) return;  // the loader dropped it: run as we are
  if (std::getenv("LD_PRELOAD") != nullptr) return;
  std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string modes;
  if (!std::getline(thp, modes) || modes.find("[madvise]") == std::string::npos) return;
  // The file itself, not /proc/self/exe: the new image's name (ps, top, pgrep -x) comes from
  // the path it is run by, and would otherwise read "exe".
  char self[4096];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
  if (n <= 0) return;
  self[n] = '\0';
  std::string value = old_tunables.empty() ? "" : old_tunables + ":";
  value += "glibc.malloc.hugetlb=1";
  if (::setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
  ::setenv("SOFFIT_RERUN", "1", 1);  // main() takes it out again, in either image
  ::execv(self, argv);
  // Not run again: go on as we are, the tunables as they were.
  if (had_tunables) {
    ::setenv("GLIBC_TUNABLES", old_tunables.c_str(), 1);
  } else {
    ::unsetenv("GLIBC_TUNABLES");
  }
}

}  // namespace

int main(int argc, char** argv) {
  RerunWithHugePages(argv);
  ::unsetenv("SOFFIT_RERUN");  // not for the processes soffit starts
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
