#include "tools/memory_plan.h"

#include <malloc.h>
#include <sys/mman.h>

#include <algorithm>
#include <cstdio>

#include "io/process_memory.h"

namespace soffit {

int64_t ResidentBeyondOverhead() {
  return std::max<int64_t>(0, ResidentBytes() - kFixedOverheadBytes);
}

int64_t HandBackIdleMemory() {
  malloc_trim(0);
  std::FILE* maps = std::fopen("/proc/self/maps", "r");
  if (maps == nullptr) return 0;
  int64_t advised = 0;
  char line[4096];
  while (std::fgets(line, sizeof line, maps) != nullptr) {
    unsigned long begin = 0, end = 0, offset = 0, inode = 0;
    char perms[8] = {0}, device[32] = {0};
    if (std::sscanf(line, "%lx-%lx %7s %lx %31s %lu", &begin, &end, perms, &offset, device,
                    &inode) != 6) {
      continue;
    }
    // File-backed (an inode), private, not writable: code, constants, relocated read-only data.
    if (inode == 0 || perms[1] == 'w' || perms[3] != 'p') continue;
#ifdef MADV_PAGEOUT
    if (madvise(reinterpret_cast<void*>(begin), end - begin, MADV_PAGEOUT) == 0) {
      advised += static_cast<int64_t>(end - begin);
    }
#endif
  }
  std::fclose(maps);
  return advised;
}

MemoryPlan PlanMemory(int64_t budget, int64_t tile_bytes, int threads, int64_t overhead) {
  MemoryPlan p;
  p.total = budget;
  // Each thread holds a read buffer, a reduction's five pinned tiles and an encode buffer per
  // writer: about 16 tiles a thread, counted here so the caches leave room for them.
  p.scratch = int64_t{16} * std::max(threads, 1) * tile_bytes;
  // A sixth of what is left is allocator slack: tile-sized buffers freed on one thread and
  // allocated on another leave glibc's heaps holding more than the caches count (measured at
  // 20 MiB over the caches at --memory 256MiB with a heap per thread; not measured again since
  // tools/main.cpp allows one heap per four cores).
  const int64_t free_bytes = budget - overhead - p.scratch;
  const int64_t rest = std::max<int64_t>(free_bytes - free_bytes / 6, 16 << 20);
  p.image_cache = std::max<int64_t>(rest / 5, 8 << 20);
  p.tile_cache = std::max<int64_t>(rest - p.image_cache, 8 << 20);
  return p;
}

int64_t MinimumBudget(int64_t tile_cache_bytes, int64_t tile_bytes, int threads, int64_t overhead) {
  // PlanMemory gives the tile cache 4/5 of 5/6 of what is free, i.e. 2/3 of it.
  const int64_t scratch = PlanMemory(0, tile_bytes, threads, overhead).scratch;
  int64_t budget = overhead + scratch + (tile_cache_bytes * 3 + 1) / 2;
  // Integer rounding in the plan can leave a few bytes short: step up until it holds.
  while (PlanMemory(budget, tile_bytes, threads, overhead).tile_cache < tile_cache_bytes) {
    budget += 1024;
  }
  return budget;
}

}  // namespace soffit
