// How a run's one `--memory` budget is divided between the stages' caches.
//
// Peak RSS = fixed overhead + the parts below, each bounded by its own cache. Where the codec
// module (io/codecs.h) is loaded, the fixed overhead is dominated by Debian's OpenImageIO, which
// loads about 260 shared libraries (ffmpeg, GDAL, OpenVDB, ...): linked into soffit, `soffit
// --version` had a peak RSS of about 137 MiB, 42 MiB of it private (static initialisers,
// relocations) and the rest clean file-backed pages. With thread stacks and allocator slack,
// kFixedOverheadBytes is what the plan sets aside for it. A command that knows before it plans
// that it will not load the module (`soffit blend` on layers libtiff reads by rows, `soffit
// pyramid` on a tiled TIFF it decodes itself) sets aside kCoreOverheadBytes instead: soffit's
// own 50 libraries (`soffit --version` now peaks at 15 MiB), stacks and slack.
//   - source images: OpenImageIO's ImageCache (io/image_reader.h), a fifth of the rest;
//   - pixels between stages: the TileCache (tiles/tile_cache.h), what remains after
//   - per-thread scratch and the writers' encode buffers (a few tiles per thread).
#pragma once

#include <cstdint>

#include "io/process_memory.h"

namespace soffit {

constexpr int64_t kFixedOverheadBytes = int64_t{144} << 20;
constexpr int64_t kCoreOverheadBytes = int64_t{40} << 20;

struct MemoryPlan {
  int64_t total = 0;
  int64_t image_cache = 0;
  int64_t tile_cache = 0;
  int64_t scratch = 0;  // per-thread buffers and writer buffers, all threads together
};

// What the process holds resident now (ResidentBytes, io/process_memory.h) beyond the fixed
// overhead the plans count (0 when less):
// in `soffit mosaic`, the code the earlier stages paged in (Ceres and OpenCV's features take
// the libraries' resident pages from 87 to 104 MiB) and heap they left. A stage that runs after
// others in one process takes it off the share of its caches (RenderJobOptions and
// CrackJobOptions::carried_bytes).
int64_t ResidentBeyondOverhead();
// Hands memory the process holds but no longer uses back to the system: the heap's free pages
// (malloc_trim), then the clean pages of the process's private read-only file mappings, which
// are the shared libraries' code and constants (madvise MADV_PAGEOUT, Linux 5.4; elsewhere a
// no-op). Debian's OpenImageIO and OpenCV bring about 270 libraries whose loading and static
// initialisers touch some 87 MiB of such pages that no stage reads again, and each stage pages
// in code the next one does not run (the align stage 17 MiB). Pages still in use fault back in
// from the file; pages shared with other processes, and dirty ones without swap, are left as
// they are. Returns the bytes of the mappings advised. Thread safety: any thread, any time;
// best called between stages, when little runs.
int64_t HandBackIdleMemory();

// `tile_bytes` is one working tile; `threads` the worker count; `overhead` the fixed overhead
// set aside (above).
MemoryPlan PlanMemory(int64_t budget, int64_t tile_bytes, int threads,
                      int64_t overhead = kFixedOverheadBytes);
// The smallest budget whose plan gives the tile cache at least `tile_cache_bytes` from the
// budget itself (PlanMemory's floors, which go over a budget too small, are not counted on).
int64_t MinimumBudget(int64_t tile_cache_bytes, int64_t tile_bytes, int threads,
                      int64_t overhead = kFixedOverheadBytes);

}  // namespace soffit
