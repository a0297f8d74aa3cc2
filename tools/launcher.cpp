// `soffit`: sets glibc's malloc tunables the command line needs before it is loaded, then
// runs it in this same process: `soffit-blend` for `soffit blend`, `soffit-cli` for the rest
// (tools/launcher.h), both next to this file. Where soffit-blend is missing (a copy that left
// it behind), soffit-cli, which has every command, runs instead.
//
// Why a separate file. Transparent huge pages for malloc's large blocks (docs/mosaic.md,
// "Memory"): where the kernel gives them only to memory that asks (THP "madvise", Debian's
// default), glibc's malloc asks only when the glibc.malloc.hugetlb tunable says so, and the
// dynamic loader reads tunables from the environment before main(). soffit used to run itself
// again with the tunable added, which loaded its 50 shared libraries twice (14 ms of every
// command; `soffit blend` on bench/blend's small set takes 0.4 s). This file links nothing but
// the C library, so the first image costs about a millisecond.
//
// Not added when the user set the tunable (glibc.malloc.hugetlb=0 turns it off), under an
// LD_PRELOAD interposer (valgrind, heaptrack: run soffit-cli or soffit-blend itself), or when
// the kernel gives huge pages to every mapping or none. The new image's name (ps, top) is
// soffit-cli or soffit-blend.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "tools/launcher.h"

namespace {

// Whether the kernel's THP mode is "madvise" (the only one where the tunable changes anything).
bool ThpOnRequest() {
  std::FILE* f = std::fopen("/sys/kernel/mm/transparent_hugepage/enabled", "r");
  if (f == nullptr) return false;
  char modes[256] = {};
  const bool read = std::fgets(modes, sizeof(modes), f) != nullptr;
  std::fclose(f);
  return read && std::strstr(modes, "[madvise]") != nullptr;
}

void AddHugePageTunable() {
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables != nullptr && std::strstr(tunables, "glibc.malloc.hugetlb") != nullptr) return;
  if (std::getenv("LD_PRELOAD") != nullptr) return;
  if (!ThpOnRequest()) return;
  constexpr const char* kHugePages = "glibc.malloc.hugetlb=1";
  const size_t old = tunables != nullptr ? std::strlen(tunables) : 0;
  char* value = static_cast<char*>(std::malloc(old + std::strlen(kHugePages) + 2));
  if (value == nullptr) return;
  value[0] = '\0';
  if (old > 0) {
    std::strcat(value, tunables);
    std::strcat(value, ":");
  }
  std::strcat(value, kHugePages);
  ::setenv("GLIBC_TUNABLES", value, 1);
}

}  // namespace

int main(int argc, char** argv) {
  // The command line sits next to this file, wherever that was run from.
  char self[4096];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
  if (n <= 0) {
    std::fprintf(stderr, "soffit: cannot find its own file (/proc/self/exe): %s\n",
                 std::strerror(errno));
    return 127;
  }
  self[n] = '\0';
  char* slash = std::strrchr(self, '/');
  const size_t dir = slash != nullptr ? static_cast<size_t>(slash - self + 1) : 0;
  AddHugePageTunable();
  const char* const names[] = {soffit::ExecutableFor(argc, argv), soffit::kCliExecutable};
  for (const char* name : names) {
    if (dir + std::strlen(name) + 1 > sizeof(self)) {
      std::fprintf(stderr, "soffit: its folder's name is too long: %s\n", self);
      return 127;
    }
    std::strcpy(self + dir, name);
    ::execv(self, argv);
    if (errno != ENOENT || name == soffit::kCliExecutable) break;
  }
  std::fprintf(stderr, "soffit: cannot run %s: %s\n", self, std::strerror(errno));
  return 127;
}
