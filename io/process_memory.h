// The process's own memory, as the kernel counts it: what the memory plans stand on and what
// the tests and reports measure. One reader for every layer (the tile cache, the stage plans,
// the run report), so they all mean the same bytes.
//
// Thread safety: any thread, any time (each call reads /proc or getrusage afresh).
#pragma once

#include <cstdint>

namespace soffit {

// The resident set size now, in bytes (/proc/self/statm); 0 where it cannot be read.
int64_t ResidentBytes();
// The peak resident set size so far, in bytes (getrusage; Linux counts it in KiB).
int64_t PeakRssBytes();

}  // namespace soffit
