// PyramidBuilder: turns full-resolution tiles, finished in any order, into every pyramid
// level and streams the levels to the writers (io/pyramid_sink.h) in one pass.
//
// Data flow. Every level is a TiledCanvas in the TileCache (tile size `tile_size`, one cache
// layer per level, TileKey::level = the level number). A producer fills level 0 tile by tile:
// either AddTile(tx, ty, pixels), or it writes into level0() itself (Write, or AcquireTile)
// and then calls TileDone(tx, ty). When the (up to) four tiles of level k under a tile of
// level k+1 are all done, they are reduced into it with Downsample2x2 (box 2x2 mean, edge
// replication, alpha weighting: tiles/downsample.h), and so on up to the 1x1 level. The
// result depends on level-0 pixels only: it is the same whatever the completion order, the
// thread count or the cache budget.
//
// Sinks. Create() calls Begin(info, *this) on every sink; the builder is their LevelReader,
// and its tile grid (tile_size()) is the cache's. A tile sink (PyramidSink::wants_tiles())
// hears TileReady(level, tx, ty) for each tile as it is finished, children before parent. A
// row sink hears RowsReady(level, r) once every tile row covering rows [0, r), and every row
// above, is complete (so a row of level k+1 is announced only after the two tile rows of
// level k beneath it were), with r strictly increasing and ending at the level's height.
// Calls into sinks are serialised: whichever worker finds new tiles or rows and wins a
// try-lock delivers them, so the other workers never wait for a writer. Sink calls run inside
// tbb::this_task_arena::isolate, so a sink may use TBB inside a call without picking up (and
// re-entering the builder through) a producer's work. Finish() delivers what is left and
// calls Finish() on every sink. After the first failure (a reduction, a tile load, a sink
// call) no sink is called again; the failure is returned from the next TileDone/AddTile and
// from Finish().
//
// Parallelism. A reduction runs as soon as its (up to) four children are done, inside the
// AddTile/TileDone (or the parent reduction) that completed them, and its rows are split over
// the TBB threads (an isolated parallel_for), so small levels are reduced while level 0 is
// still being produced and even the one-tile levels keep every core busy. Nothing is spawned
// to outlive the call: producers may be TBB workers or plain threads (which may exit before
// Finish), calling AddTile/TileDone from many threads at once. A TileDone costs on average a
// third of a tile reduction (a level-1 tile per four level-0 tiles, and so on up).
//
// Memory. Pixels live only in the cache and its store. In flight, each reduction pins its four
// children and its output (5 tiles), and a sink read pins one tile, so the cache budget
// should be at least MinimumBudgetBytes(); below that it goes over by the pinned tiles rather
// than fail. A tile is freed (TileCache::Discard: no spill, no store copy) as soon as its
// parent is reduced and every sink is done with it: a tile sink by Release(), row sinks by
// RowsConsumed(). So the working set is what the producer's order leaves waiting. With tile
// sinks and a producer in Z order it is a few tiles per level plus the sinks' backlog, and
// does not grow with the canvas (Deep Zoom's overlap adds the tiles along the Z blocks'
// seams, which spill at worst). With row sinks, or a raster-order producer, it is a few tile
// rows of level 0: SuggestedBudgetBytes() (about four) avoids re-reading level 0 from the
// store. A sink that never reports keeps everything: the store then holds what the cache
// cannot, about 4/3 of level 0's bytes, less with zstd or all-zero tiles. Bookkeeping outside
// the cache: about 6 bytes per tile.
//
// Call order: Create; AddTile/TileDone exactly once per level-0 tile (any order, any thread);
// Finish once, after every AddTile/TileDone has returned; then destroy. Destroying without
// Finish abandons the pyramid (sinks get no Finish).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "io/progress.h"
#include "io/pyramid_sink.h"
#include "io/status.h"
#include "tiles/downsample.h"
#include "tiles/tile_cache.h"
#include "tiles/tiled_canvas.h"

namespace soffit {

struct PyramidBuilderOptions {
  int tile_size = 256;  // of the cache tiles (even); the writers choose their own tile size
  // With 2 or 4 channels the last one is alpha: colour averages are weighted by alpha so that
  // no-data (alpha 0) does not darken edges. False averages every channel alike.
  bool alpha_weighted = true;
  // Advanced once per finished tile of any level; total = PyramidBuilder::total_tiles().
  Progress* progress = nullptr;
};

class PyramidBuilder final : public LevelReader {
 public:
  // Makes one canvas per level in `cache` (which must outlive the builder) and calls Begin on
  // every sink (not owned; they must outlive the builder). Fails on a bad PyramidInfo, or with
  // the first sink's failed Begin.
  static Result<std::unique_ptr<PyramidBuilder>> Create(TileCache* cache, const PyramidInfo& info,
                                                        std::vector<PyramidSink*> sinks,
                                                        PyramidBuilderOptions options = {});
  ~PyramidBuilder() override;
  PyramidBuilder(const PyramidBuilder&) = delete;
  PyramidBuilder& operator=(const PyramidBuilder&) = delete;

  const PyramidInfo& info() const { return info_; }
  // The levels made: the most any sink reads (PyramidSink::levels_read), every level down to
  // 1x1 without sinks.
  int level_count() const { return static_cast<int>(levels_.size()); }
  int tile_size() const override { return options_.tile_size; }
  int64_t tiles_x(int level) const { return levels_[level].canvas->tiles_x(); }
  int64_t tiles_y(int level) const { return levels_[level].canvas->tiles_y(); }
  int64_t total_tiles() const { return total_tiles_; }

  // The full-resolution canvas, for producers that write into it before calling TileDone.
  TiledCanvas& level0() { return *levels_[0].canvas; }
  const TiledCanvas& level(int k) const { return *levels_[k].canvas; }

  // Copies tile (tx, ty) of level 0 from `pixels` and marks it done. `pixels` holds the tile's
  // canvas part only — TileWidth(tx) x TileHeight(ty) of level0(), rows `stride` bytes apart
  // (0 = packed) — so edge tiles are smaller. Thread safe.
  Status AddTile(int64_t tx, int64_t ty, const void* pixels, int64_t stride = 0);
  // Tile (tx, ty) of level 0 is final: all its pixels are written and no handle to it is held
  // for writing. Each tile must be reported exactly once. Thread safe; performs the reductions
  // this tile completes, and delivers any rows that became final (see "Parallelism").
  Status TileDone(int64_t tx, int64_t ty);
  // Back-pressure for raster-order producers: returns once every row sink has consumed all
  // but at most `max_pending_rows` of the level-0 rows announced so far, and every tile sink's
  // backlog is at most that many rows' worth of tiles, freeing consumed tiles on the way.
  // A producer that calls it before each new tile row keeps the sinks' backlog, and so the
  // cache, to a few tile rows; without it a producer faster than the writers fills the cache
  // and the rest spills. Returns at once when a sink does not report consumption.
  // `max_pending_rows` must exceed the tallest band of rows any row sink needs before it
  // consumes anything (its tile height plus overlap), or the wait never ends. Thread safe.
  Status WaitForSinks(int64_t max_pending_rows);
  // Back-pressure for producers in any order (used with tile sinks): delivers what is queued,
  // then returns once every tile sink's backlog (PyramidSink::backlog(): tiles complete but
  // not yet written) is at most `max_backlog`. Row sinks are not waited for. A backlog always
  // drains by itself, so this cannot wait forever. Thread safe.
  Status WaitForTileSinks(int64_t max_backlog);
  // Announces the last rows and finishes every sink (the reductions are all done by the time
  // the last TileDone returns). Fails if a level-0 tile was never reported.
  Status Finish();

  // LevelReader: reads finished tiles of any level (thread safe, may run alongside the
  // reductions). A rectangle outside the level, or over a tile not finished yet or already
  // freed, is an error.
  Status Read(int level, int64_t x, int64_t y, int64_t w, int64_t h, void* out) const override;
  // LevelReader: tile sinks' release of a tile (see "Memory"). Thread safe.
  void Release(int level, int64_t tx, int64_t ty) const override;

  // Budget below which the cache goes over budget by pinned tiles (see "Memory").
  static int64_t MinimumBudgetBytes(const PyramidInfo& info, int tile_size, int threads);
  // Budget with which a raster-order producer never makes level 0 spill before it is reduced.
  static int64_t SuggestedBudgetBytes(const PyramidInfo& info, int tile_size, int threads);

 private:
  struct Level {
    std::unique_ptr<TiledCanvas> canvas;
    // Level 0: 1 once the tile is done (catches a tile reported twice). Level k > 0: how many
    // of the tile's children are done; the one that completes the set starts the reduction.
    std::unique_ptr<std::atomic<uint8_t>[]> tile_state;
    // Per tile: kPending, kReadable (finished), kFreed.
    std::unique_ptr<std::atomic<uint8_t>[]> readable;
    // Per tile: who still needs it (the parent's reduction, each tile sink, the row sinks
    // together); the last to let go frees it.
    std::unique_ptr<std::atomic<int16_t>[]> holds;
    std::vector<int32_t> row_tiles_done;  // guarded by frontier_mutex_
    int64_t frontier = 0;                 // tile rows complete from the top; frontier_mutex_
    std::atomic<int64_t> tiles_done{0};
    std::atomic<int64_t> announced_rows{0};
    // Row sinks: tile rows above the cursor have had the row sinks' hold dropped. Guarded by
    // release_mutex_.
    int64_t release_cursor_ty = 0;
  };
  struct Announcement {
    int level;
    int64_t rows;
  };
  struct TileAnnouncement {
    int level;
    int64_t tx, ty;
  };
  static constexpr uint8_t kPending = 0, kReadable = 1, kFreed = 2;

  PyramidBuilder(TileCache* cache, const PyramidInfo& info, std::vector<PyramidSink*> sinks,
                 PyramidBuilderOptions options);
  Status Init();
  int ExpectedChildren(int level, int64_t tx, int64_t ty) const;
  // Records a finished tile of `level`: advances the row frontier and starts the parent's
  // reduction when this was its last child.
  void TileFinished(int level, int64_t tx, int64_t ty);
  // Reduces tile (tx, ty) of `level` from the level below and reports it finished (which may
  // reduce its parent in turn); failures are recorded.
  void RunReduction(int level, int64_t tx, int64_t ty);
  Status Reduce(int level, int64_t tx, int64_t ty);
  void Deliver(bool blocking);
  // Drops the row sinks' hold on the tile rows every row sink has consumed
  // (PyramidSink::RowsConsumed), and retries frees that found a tile pinned. Whoever wins a
  // try-lock does it.
  void ReleaseConsumed();
  // The rows of `level` every row sink has consumed (capped at the announced rows).
  int64_t RowsConsumedByRowSinks(int level) const;
  // One holder lets go of a tile; the last one frees it (or queues the free when a late
  // reader or a spill still pins it).
  void DropHold(int level, int64_t tx, int64_t ty) const;
  int16_t InitialHolds(int level) const;
  void Fail(Status status);
  Status FirstError() const;

  TileCache* cache_;
  PyramidInfo info_;
  std::vector<PyramidSink*> sinks_;
  std::vector<PyramidSink*> row_sinks_;
  std::vector<PyramidSink*> tile_sinks_;
  PyramidBuilderOptions options_;
  DownsampleFormat format_;
  std::vector<Level> levels_;
  int64_t total_tiles_ = 0;

  std::mutex frontier_mutex_;  // frontiers, row counts and the announcement queues
  std::vector<Announcement> queue_;
  std::vector<TileAnnouncement> tile_queue_;
  std::mutex sink_mutex_;  // held while calling into sinks
  std::mutex release_mutex_;
  mutable std::mutex deferred_mutex_;
  mutable std::vector<TileKey> deferred_frees_;  // freed tiles that were still pinned
  mutable std::atomic<int64_t> bad_releases_{0};

  std::atomic<bool> failed_{false};
  mutable std::mutex error_mutex_;
  Status error_;
  std::atomic<bool> finished_{false};  // read by producers' TileDone on any thread
};

}  // namespace soffit
