#include "tiles/raster_tile_loop.h"

#include <tbb/parallel_pipeline.h>

#include <algorithm>

namespace soffit {

void RasterTileLoop(int64_t tiles_x, int64_t tiles_y, int tokens,
                    const std::function<Status(int64_t ty)>& before_row,
                    const std::function<void(int64_t tx, int64_t ty)>& tile) {
  const int64_t total = tiles_x * tiles_y;
  int64_t next = 0;
  tbb::parallel_pipeline(
      static_cast<size_t>(std::max(tokens, 1)),
      tbb::make_filter<void, int64_t>(tbb::filter_mode::serial_in_order,
                                      [&](tbb::flow_control& fc) -> int64_t {
                                        if (next >= total) {
                                          fc.stop();
                                          return 0;
                                        }
                                        if (next % tiles_x == 0) {
                                          const Status s = before_row(next / tiles_x);
                                          if (!s.ok()) throw StatusError(s);
                                        }
                                        return next++;
                                      }) &
          tbb::make_filter<int64_t, void>(tbb::filter_mode::parallel, [&](int64_t i) {
            tile(i % tiles_x, i / tiles_x);
          }));
}

}  // namespace soffit
