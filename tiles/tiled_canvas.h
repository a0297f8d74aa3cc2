// TiledCanvas: a typed raster of any size whose pixels live in the TileCache, tile by tile.
//
// A canvas is width x height pixels of `channels` interleaved samples of one SampleType,
// cut into square tiles of `tile_size` pixels. Each canvas owns one cache layer (registered
// at Create, dropped by the destructor, which also deletes the layer's store file); tile
// (tx, ty) is TileKey{layer, level, tx, ty}, where `level` is a tag the creator chooses (the
// pyramid builder uses its level number) so keys read well in logs. A tile's bytes are
// tile_size rows of tile_size pixels; the part of an edge tile outside the canvas is padding
// that region calls never read and that the canvas keeps zero where it writes whole tiles.
//
// New tiles come from the canvas's fill function (e.g. a render stage producing the tile on
// demand), or are zero when there is none: a fresh canvas reads as zeros.
//
// Regions: Read/Write copy a rectangle that must lie inside the canvas, between caller memory
// (rows of w pixels, `stride` bytes apart; 0 = packed) and as many tiles as it crosses,
// pinning each tile once. ReadHalo reads a rectangle that may extend past the edges (the
// input of a (tile, halo) stage), filling outside pixels by clamping to the nearest edge pixel
// (kClamp) or with zeros (kZero).
//
// Thread safety: every method may be called from many threads at once. Concurrent writes must
// touch disjoint pixels (the cache does not lock pixels); a read overlapping a concurrent
// write of the same pixels sees old or new values, i.e. it is the caller's race.
// Memory: a region call pins one tile at a time and allocates nothing; all pixels are in the
// cache, within its budget.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "io/pyramid_sink.h"
#include "io/status.h"
#include "tiles/tile_cache.h"
#include "tiles/tile_key.h"

namespace soffit {

enum class EdgeMode { kClamp, kZero };

struct CanvasSpec {
  int64_t width = 0;
  int64_t height = 0;
  int channels = 1;
  SampleType sample = SampleType::kUint8;
  int tile_size = 256;  // even, >= 2; 256 matches the TIFF/DZI writers' default
  int level = 0;        // TileKey::level of every tile (a tag, see above)
  std::string name = "canvas";

  int64_t bytes_per_pixel() const { return channels * BytesPerSample(sample); }
  int64_t tiles_x() const { return (width + tile_size - 1) / tile_size; }
  int64_t tiles_y() const { return (height + tile_size - 1) / tile_size; }
  int64_t tile_bytes() const { return int64_t{tile_size} * tile_size * bytes_per_pixel(); }
  // Checks sizes against the TileKey bit widths, channels 1..4, tile size.
  Status Check() const;
};

class TiledCanvas {
 public:
  // `cache` must outlive the canvas. `fill` (may be empty: zeros) creates tiles never written.
  static Result<std::unique_ptr<TiledCanvas>> Create(TileCache* cache, CanvasSpec spec,
                                                     TileFillFn fill = {});
  ~TiledCanvas();
  TiledCanvas(const TiledCanvas&) = delete;
  TiledCanvas& operator=(const TiledCanvas&) = delete;

  const CanvasSpec& spec() const { return spec_; }
  int64_t width() const { return spec_.width; }
  int64_t height() const { return spec_.height; }
  int channels() const { return spec_.channels; }
  SampleType sample() const { return spec_.sample; }
  int tile_size() const { return spec_.tile_size; }
  int64_t tiles_x() const { return spec_.tiles_x(); }
  int64_t tiles_y() const { return spec_.tiles_y(); }
  int64_t bytes_per_pixel() const { return bpp_; }
  // Bytes between rows of a tile (tile_size pixels).
  int64_t tile_stride() const { return tile_size() * bpp_; }
  // Pixels of tile column tx / row ty inside the canvas (tile_size except at the far edge).
  int64_t TileWidth(int64_t tx) const;
  int64_t TileHeight(int64_t ty) const;
  uint32_t layer() const { return layer_; }
  TileKey KeyOf(int64_t tx, int64_t ty) const;
  TileCache& cache() const { return *cache_; }

  // Direct access for producers and reducers that work tile by tile. With kOverwrite the
  // caller writes every byte, padding included.
  Result<TileHandle> AcquireTile(int64_t tx, int64_t ty, TileAccess access) const;

  Status Read(int64_t x, int64_t y, int64_t w, int64_t h, void* out, int64_t stride = 0) const;
  // Tiles the rectangle covers entirely (all their canvas pixels) are overwritten without
  // being loaded first; partly covered tiles are read, then modified.
  Status Write(int64_t x, int64_t y, int64_t w, int64_t h, const void* in, int64_t stride = 0);
  Status ReadHalo(int64_t x, int64_t y, int64_t w, int64_t h, EdgeMode mode, void* out,
                  int64_t stride = 0) const;

 private:
  TiledCanvas(TileCache* cache, CanvasSpec spec, uint32_t layer);
  Status CheckInside(int64_t x, int64_t y, int64_t w, int64_t h, const char* what) const;

  TileCache* cache_;
  CanvasSpec spec_;
  int64_t bpp_;
  uint32_t layer_;
};

}  // namespace soffit
