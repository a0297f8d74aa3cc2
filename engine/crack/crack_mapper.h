// MapCracks: STRUM crack detection and crack density over a whole canvas (a mosaic of any
// size), tile by tile in bounded memory. `soffit cracks` runs it on a TIFF; the mosaic
// pipeline runs it on its own canvas through the same CrackCanvasSource interface.
//
// Passes, each a tbb::parallel_pipeline over tiles in raster order with `tokens` in flight:
//   1. blocks: per work tile of work_tile_blocks^2 blocks, the grey pixels plus kCrackHalo
//      (crack_planes.h) are read from the source, the planes computed, every block's features
//      computed and classified; a block with any no-data pixel is not valid (and not a crack).
//      Results go to two block-grid canvases in the tile cache (segment; score, width, crack,
//      valid). Then the crack blocks are grown by hysteresis (crack_detector.h ApplyHysteresis)
//      per block tile with a margin, into a third block canvas.
//   2. tables: the summed-area tables of crack blocks and of valid blocks
//      (tiled_summed_area_table.h), built from those canvases in raster order of their tiles.
//   3. maps: per output tile of tile_size pixels, the crack mask of the tile plus the clean-up
//      halo is drawn from the blocks around it and cleaned (crack_mask.h), its core goes to the
//      mask pyramid, its skeleton is traced into polyline pieces (crack_skeleton.h); the
//      density of the tile (crack_density.h) goes to the density pyramid and, coloured, to the
//      heatmap pyramid. Before each tile row the pass waits for the pyramid writers
//      (PyramidBuilder::WaitForSinks), so their backlog stays a few rows.
// Then the pieces are joined into polylines and the per-region statistics computed.
//
// Results are a function of the canvas and the options, not of the tile sizes, the token
// count or the threads: blocks depend only on their neighbourhood (crack_detector.h), the mask
// clean-up of a window is exact in its core, densities come from exact integer sums.
//
// Memory: pixels live in the tile cache (block canvases: 36 bytes per block; tables: 16 bytes
// per block; the three pyramids as PyramidBuilder documents), plus per token the scratch of
// one tile, ScratchBytesPerToken(). Thread safety: one call at a time per cache layer set;
// the source's Read must be thread safe. The classifier is shared read-only.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "engine/crack/crack_classifier.h"
#include "engine/crack/crack_density.h"
#include "engine/crack/crack_polylines.h"
#include "engine/crack/crack_region_stats.h"
#include "engine/crack/crack_training.h"
#include "io/pyramid_sink.h"
#include "io/status.h"
#include "tiles/tile_cache.h"

namespace soffit {

class CrackCanvasSource {
 public:
  virtual ~CrackCanvasSource() = default;
  virtual int64_t width() const = 0;
  virtual int64_t height() const = 0;
  // Grey (0..255) and validity (0 = no data) of [x, x + w) x [y, y + h), which lies inside
  // the canvas, as packed rows. Called from many threads at once.
  virtual Status Read(int64_t x, int64_t y, int w, int h, uint8_t* grey, uint8_t* valid) const = 0;
  // Called once, after the last Read (the blocks pass), from the calling thread: the later
  // passes read only the block canvases, so a source may free its caches here to give their
  // memory to the pyramids.
  virtual void ReadsDone() const {}
};

struct CrackMapOptions {
  CrackDetectOptions detect;  // block size, percentile, mask clean-up, threshold
  SurfaceFrame frame;         // mm per pixel and the surface origin
  int work_tile_blocks = 24;  // pass 1 tile side, in blocks
  int tile_size = 256;        // pass 3 tile side (and the pyramids' cache tiles), even
  int table_tile = 64;        // summed-area table tile side, in blocks
  int block_tile = 64;        // block canvas tile side, in blocks (even)
  double density_window_mm = 300;
  double density_max = 0.10;     // top of the heatmap's colour scale
  double segment_m = 1.0;        // span segments of the region statistics
  double min_polyline_px = 3;    // shorter skeleton spurs are dropped
  int tokens = 4;                // tiles in flight per pass
  int64_t max_pending_rows = 0;  // writer backlog before a tile row waits (0: 4 tile rows)

  Status Check() const;
  DensityOptions density() const;
};

struct CrackMapOutputs {
  std::vector<PyramidSink*> mask;     // 1 channel uint8, 255 = crack
  std::vector<PyramidSink*> density;  // 1 channel float32, share of the window in crack blocks
  std::vector<PyramidSink*> heatmap;  // 4 channels uint8, RGBA (alpha 0: no data)
};

struct CrackMapSummary {
  int64_t width = 0, height = 0;
  BlockGrid grid;
  int64_t valid_blocks = 0;
  int64_t crack_blocks = 0;
  CrackPolylineSet polylines;
  CrackRegionStats regions;
  double seconds_blocks = 0, seconds_tables = 0, seconds_maps = 0;
  int64_t cache_peak_bytes = 0;
};

// Scratch memory one token of pass 1 or 3 needs outside the tile cache (the larger pass).
int64_t ScratchBytesPerToken(const CrackMapOptions& options);

Result<CrackMapSummary> MapCracks(const CrackCanvasSource& source,
                                  const CrackClassifier& classifier, const CrackMapOptions& options,
                                  TileCache* cache, const CrackMapOutputs& outputs);

}  // namespace soffit
