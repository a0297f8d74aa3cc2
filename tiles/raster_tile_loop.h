// RasterTileLoop: the loop every tile producer (render, blend) runs. Tiles in raster order on
// TBB's pool, at most `tokens` in flight (a memory bound: each holds its scratch), and one
// call before each tile row, in order, where the producer holds back until the pyramid
// writers have caught up (PyramidBuilder::WaitForSinks), so their backlog stays bounded.
//
// Contract: `before_row(ty)` runs on one thread at a time, in row order, before any tile of
// row ty; a non-ok Status stops the loop. `tile(tx, ty)` runs on many threads at once; it
// reports failure by throwing StatusError (io/status.h). Either failure is rethrown to the
// caller as StatusError once the tiles in flight have finished; no tile starts after it.
#pragma once

#include <cstdint>
#include <functional>

#include "io/status.h"

namespace soffit {

void RasterTileLoop(int64_t tiles_x, int64_t tiles_y, int tokens,
                    const std::function<Status(int64_t ty)>& before_row,
                    const std::function<void(int64_t tx, int64_t ty)>& tile);

}  // namespace soffit
