#include "tiles/pyramid_builder.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <thread>

namespace soffit {
namespace {

// Rows of an output tile per parallel chunk: 16 chunks for a 256-pixel tile, enough to spread
// one tile over all cores on the last levels, coarse enough to keep TBB's overhead small.
constexpr int kRowGrain = 16;

}  // namespace

Result<std::unique_ptr<PyramidBuilder>> PyramidBuilder::Create(TileCache* cache,
                                                               const PyramidInfo& info,
                                                               std::vector<PyramidSink*> sinks,
                                                               PyramidBuilderOptions options) {
  std::unique_ptr<PyramidBuilder> builder(
      new PyramidBuilder(cache, info, std::move(sinks), options));
  SOFFIT_RETURN_IF_ERROR(builder->Init());
  for (PyramidSink* sink : builder->sinks_) {
    SOFFIT_RETURN_IF_ERROR(sink->Begin(builder->info_, *builder));
  }
  return builder;
}

PyramidBuilder::PyramidBuilder(TileCache* cache, const PyramidInfo& info,
                               std::vector<PyramidSink*> sinks, PyramidBuilderOptions options)
    : cache_(cache), info_(info), sinks_(std::move(sinks)), options_(options) {
  for (PyramidSink* sink : sinks_) (sink->wants_tiles() ? tile_sinks_ : row_sinks_).push_back(sink);
}

PyramidBuilder::~PyramidBuilder() = default;

Status PyramidBuilder::Init() {
  if (info_.width <= 0 || info_.height <= 0) {
    return Status::Invalid("pyramid: size: must be positive, got " + std::to_string(info_.width) +
                           "x" + std::to_string(info_.height));
  }
  format_.tile_size = options_.tile_size;
  format_.channels = info_.channels;
  format_.sample = info_.sample;
  format_.alpha = options_.alpha_weighted && (info_.channels == 2 || info_.channels == 4);
  // Only the levels some sink reads (all of them without sinks, for callers that read the
  // levels themselves).
  int count = sinks_.empty() ? info_.level_count() : 1;
  for (const PyramidSink* sink : sinks_) count = std::max(count, sink->levels_read(info_));
  count = std::min(count, info_.level_count());
  levels_ = std::vector<Level>(static_cast<size_t>(count));
  for (int k = 0; k < count; ++k) {
    CanvasSpec spec;
    spec.width = info_.level_width(k);
    spec.height = info_.level_height(k);
    spec.channels = info_.channels;
    spec.sample = info_.sample;
    spec.tile_size = options_.tile_size;
    spec.level = k;
    spec.name = "pyramid level " + std::to_string(k);
    Result<std::unique_ptr<TiledCanvas>> canvas = TiledCanvas::Create(cache_, spec);
    if (!canvas.ok()) return canvas.status();
    Level& level = levels_[static_cast<size_t>(k)];
    level.canvas = std::move(canvas).value();
    const int64_t tiles = level.canvas->tiles_x() * level.canvas->tiles_y();
    level.tile_state.reset(new std::atomic<uint8_t>[static_cast<size_t>(tiles)]);
    level.readable.reset(new std::atomic<uint8_t>[static_cast<size_t>(tiles)]);
    level.holds.reset(new std::atomic<int16_t>[static_cast<size_t>(tiles)]);
    const int16_t holds = InitialHolds(k);
    for (int64_t i = 0; i < tiles; ++i) {
      level.tile_state[i].store(0, std::memory_order_relaxed);
      level.readable[i].store(kPending, std::memory_order_relaxed);
      level.holds[i].store(holds, std::memory_order_relaxed);
    }
    level.row_tiles_done.assign(static_cast<size_t>(level.canvas->tiles_y()), 0);
    total_tiles_ += tiles;
  }
  return Status::Ok();
}

int64_t PyramidBuilder::MinimumBudgetBytes(const PyramidInfo& info, int tile_size, int threads) {
  const int64_t tile_bytes = int64_t{tile_size} * tile_size * info.bytes_per_pixel();
  return int64_t{6} * std::max(threads, 1) * tile_bytes;
}

int64_t PyramidBuilder::SuggestedBudgetBytes(const PyramidInfo& info, int tile_size, int threads) {
  // Two tile rows of level 0 (the row being produced and the one waiting for it), one of
  // level 1, half of level 2...: about 4 tile rows of level 0 in all, plus the pinned tiles.
  const int64_t tile_bytes = int64_t{tile_size} * tile_size * info.bytes_per_pixel();
  const int64_t tiles_x = (info.width + tile_size - 1) / tile_size;
  return 4 * tiles_x * tile_bytes + MinimumBudgetBytes(info, tile_size, threads);
}

void PyramidBuilder::Fail(Status status) {
  std::lock_guard lock(error_mutex_);
  if (error_.ok()) error_ = std::move(status);
  failed_.store(true, std::memory_order_release);
}

Status PyramidBuilder::FirstError() const {
  std::lock_guard lock(error_mutex_);
  return error_;
}

Status PyramidBuilder::AddTile(int64_t tx, int64_t ty, const void* pixels, int64_t stride) {
  if (failed_.load(std::memory_order_acquire)) return FirstError();
  TiledCanvas& canvas = level0();
  if (tx < 0 || ty < 0 || tx >= canvas.tiles_x() || ty >= canvas.tiles_y()) {
    return TileDone(tx, ty);  // reports the bad coordinates
  }
  const int64_t ts = canvas.tile_size();
  Status s =
      canvas.Write(tx * ts, ty * ts, canvas.TileWidth(tx), canvas.TileHeight(ty), pixels, stride);
  if (!s.ok()) {
    Fail(s);
    return s;
  }
  return TileDone(tx, ty);
}

Status PyramidBuilder::TileDone(int64_t tx, int64_t ty) {
  if (failed_.load(std::memory_order_acquire)) return FirstError();
  if (finished_.load(std::memory_order_acquire)) {
    return Status::Internal("pyramid: TileDone after Finish");
  }
  const TiledCanvas& canvas = *levels_[0].canvas;
  if (tx < 0 || ty < 0 || tx >= canvas.tiles_x() || ty >= canvas.tiles_y()) {
    return Status::Internal("pyramid: tile (" + std::to_string(tx) + "," + std::to_string(ty) +
                            ") outside the " + std::to_string(canvas.tiles_x()) + "x" +
                            std::to_string(canvas.tiles_y()) + " tiles of level 0");
  }
  if (levels_[0].tile_state[ty * canvas.tiles_x() + tx].exchange(1) != 0) {
    return Status::Internal("pyramid: tile (" + std::to_string(tx) + "," + std::to_string(ty) +
                            ") of level 0 reported done twice");
  }
  TileFinished(0, tx, ty);
  return failed_.load(std::memory_order_acquire) ? FirstError() : Status::Ok();
}

int16_t PyramidBuilder::InitialHolds(int level) const {
  const int parent = level + 1 < level_count() ? 1 : 0;  // levels_ is sized before it is filled
  return static_cast<int16_t>(parent + static_cast<int>(tile_sinks_.size()) +
                              (row_sinks_.empty() ? 0 : 1));
}

int PyramidBuilder::ExpectedChildren(int level, int64_t tx, int64_t ty) const {
  const int64_t cx = levels_[level - 1].canvas->tiles_x();
  const int64_t cy = levels_[level - 1].canvas->tiles_y();
  const int nx = 2 * tx + 1 < cx ? 2 : 1;
  const int ny = 2 * ty + 1 < cy ? 2 : 1;
  return nx * ny;
}

void PyramidBuilder::TileFinished(int level, int64_t tx, int64_t ty) {
  Level& l = levels_[level];
  l.tiles_done.fetch_add(1, std::memory_order_acq_rel);
  l.readable[ty * l.canvas->tiles_x() + tx].store(kReadable, std::memory_order_release);
  if (options_.progress != nullptr) options_.progress->Advance();
  {
    // Rows are announced before the parent can be counted below, so a level's rows always
    // reach the sinks before the rows of the level above that depend on them.
    std::lock_guard lock(frontier_mutex_);
    ++l.row_tiles_done[static_cast<size_t>(ty)];
    const int64_t before = l.frontier;
    const int64_t tiles_x = l.canvas->tiles_x();
    while (l.frontier < l.canvas->tiles_y() &&
           l.row_tiles_done[static_cast<size_t>(l.frontier)] == tiles_x) {
      ++l.frontier;
    }
    if (l.frontier != before) {
      queue_.push_back({level, std::min(l.frontier * tile_size(), l.canvas->height())});
    }
    if (!tile_sinks_.empty()) tile_queue_.push_back({level, tx, ty});
  }
  if (level + 1 < level_count()) {
    const int parent = level + 1;
    const int64_t px = tx / 2, py = ty / 2;
    Level& p = levels_[parent];
    const int64_t index = py * p.canvas->tiles_x() + px;
    const int done = p.tile_state[index].fetch_add(1, std::memory_order_acq_rel) + 1;
    if (done == ExpectedChildren(parent, px, py)) {
      // Reduce here rather than spawn: a task spawned by a producer that is not a TBB worker
      // could be stranded in its thread's pool when it exits. The rows are split over the TBB
      // threads instead, so every core still helps.
      RunReduction(parent, px, py);
    }
  }
  Deliver(/*blocking=*/false);
  ReleaseConsumed();
}

void PyramidBuilder::ReleaseConsumed() {
  std::unique_lock lock(release_mutex_, std::try_to_lock);
  if (!lock.owns_lock() || failed_.load(std::memory_order_acquire)) return;
  if (!row_sinks_.empty()) {
    const int64_t ts = tile_size();
    for (int k = 0; k < level_count(); ++k) {
      Level& l = levels_[k];
      const int64_t limit = RowsConsumedByRowSinks(k);
      const TiledCanvas& canvas = *l.canvas;
      while (l.release_cursor_ty < canvas.tiles_y() &&
             std::min(canvas.height(), (l.release_cursor_ty + 1) * ts) <= limit) {
        for (int64_t tx = 0; tx < canvas.tiles_x(); ++tx) DropHold(k, tx, l.release_cursor_ty);
        ++l.release_cursor_ty;
      }
    }
  }
  std::vector<TileKey> retry;
  {
    std::lock_guard deferred_lock(deferred_mutex_);
    retry.swap(deferred_frees_);
  }
  for (const TileKey& key : retry) {
    if (!cache_->Discard(key)) {
      std::lock_guard deferred_lock(deferred_mutex_);
      deferred_frees_.push_back(key);
    }
  }
}

void PyramidBuilder::DropHold(int level, int64_t tx, int64_t ty) const {
  const Level& l = levels_[level];
  const int64_t i = ty * l.canvas->tiles_x() + tx;
  const int16_t before = l.holds[i].fetch_sub(1, std::memory_order_acq_rel);
  if (before > 1) return;
  if (before < 1) {  // a sink released a tile twice: keep it, and report at Finish
    l.holds[i].fetch_add(1, std::memory_order_acq_rel);
    bad_releases_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  l.readable[i].store(kFreed, std::memory_order_release);
  const TileKey key = l.canvas->KeyOf(tx, ty);
  if (!cache_->Discard(key)) {
    std::lock_guard lock(deferred_mutex_);
    deferred_frees_.push_back(key);
  }
}

void PyramidBuilder::Release(int level, int64_t tx, int64_t ty) const {
  if (level < 0 || level >= level_count() || tx < 0 || ty < 0 ||
      tx >= levels_[level].canvas->tiles_x() || ty >= levels_[level].canvas->tiles_y() ||
      levels_[level].readable[ty * levels_[level].canvas->tiles_x() + tx].load(
          std::memory_order_acquire) == kPending) {
    bad_releases_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  DropHold(level, tx, ty);
}

void PyramidBuilder::RunReduction(int level, int64_t tx, int64_t ty) {
  if (failed_.load(std::memory_order_acquire)) return;
  Status s = Reduce(level, tx, ty);
  if (!s.ok()) {
    Fail(std::move(s));
    return;
  }
  // The children are unpinned: the reduction lets go of them.
  const TiledCanvas& src = *levels_[level - 1].canvas;
  for (int64_t cy = 2 * ty; cy < std::min(2 * ty + 2, src.tiles_y()); ++cy) {
    for (int64_t cx = 2 * tx; cx < std::min(2 * tx + 2, src.tiles_x()); ++cx) {
      DropHold(level - 1, cx, cy);
    }
  }
  TileFinished(level, tx, ty);
}

Status PyramidBuilder::Reduce(int level, int64_t tx, int64_t ty) {
  const TiledCanvas& src = *levels_[level - 1].canvas;
  const TiledCanvas& dst = *levels_[level].canvas;
  const int64_t ts = tile_size();
  TileHandle children[2][2];
  DownsampleQuad quad;
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const int64_t cx = 2 * tx + dx, cy = 2 * ty + dy;
      if (cx >= src.tiles_x() || cy >= src.tiles_y()) continue;
      Result<TileHandle> child = src.AcquireTile(cx, cy, TileAccess::kRead);
      if (!child.ok()) return child.status();
      children[dy][dx] = std::move(child).value();
      quad.src[dy][dx] = children[dy][dx].data();
    }
  }
  quad.src_width = std::min(2 * ts, src.width() - 2 * ts * tx);
  quad.src_height = std::min(2 * ts, src.height() - 2 * ts * ty);
  Result<TileHandle> out = dst.AcquireTile(tx, ty, TileAccess::kOverwrite);
  if (!out.ok()) return out.status();
  std::byte* pixels = out->mutable_data();
  const int rows = static_cast<int>(ts);
  // Isolated: while this thread waits for the rows it must not pick up other work of the
  // producer's (e.g. another tile's AddTile and its reduction), which would stack a second set
  // of pinned tiles on this thread.
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, rows, kRowGrain),
                      [&](const tbb::blocked_range<int>& r) {
                        Downsample2x2(quad, format_, pixels, r.begin(), r.end());
                      });
  });
  return Status::Ok();
}

void PyramidBuilder::Deliver(bool blocking) {
  while (true) {
    std::unique_lock sink_lock(sink_mutex_, std::defer_lock);
    if (blocking) {
      sink_lock.lock();
    } else if (!sink_lock.try_lock()) {
      return;  // the holder delivers our rows: it re-checks the queue after unlocking
    }
    while (true) {
      std::vector<Announcement> batch;
      std::vector<TileAnnouncement> tiles;
      {
        std::lock_guard lock(frontier_mutex_);
        batch.swap(queue_);
        tiles.swap(tile_queue_);
      }
      if (batch.empty() && tiles.empty()) break;
      // Tiles in the order they were finished: children before parents.
      for (const TileAnnouncement& t : tiles) {
        if (failed_.load(std::memory_order_acquire)) break;
        for (PyramidSink* sink : tile_sinks_) {
          Status s;
          tbb::this_task_arena::isolate([&] { s = sink->TileReady(t.level, t.tx, t.ty); });
          if (!s.ok()) {
            Fail(std::move(s));
            break;
          }
        }
      }
      // Coalesce to the highest row count per level, delivered from level 0 up: still
      // increasing per level, and still below-before-above.
      std::map<int, int64_t> rows;
      for (const Announcement& a : batch) rows[a.level] = std::max(rows[a.level], a.rows);
      for (const auto& entry : rows) {
        const int level = entry.first;
        const int64_t r = entry.second;
        if (failed_.load(std::memory_order_acquire)) break;
        levels_[level].announced_rows.store(r, std::memory_order_release);
        for (PyramidSink* sink : row_sinks_) {
          // Isolated: a sink that runs TBB work inside the call must not, while it waits, pick
          // up other work (a producer's AddTile) that would re-enter Deliver on this thread.
          Status s;
          tbb::this_task_arena::isolate([&] { s = sink->RowsReady(level, r); });
          if (!s.ok()) {
            Fail(std::move(s));
            break;
          }
        }
      }
    }
    sink_lock.unlock();
    std::lock_guard lock(frontier_mutex_);
    if (queue_.empty() && tile_queue_.empty()) return;
  }
}

int64_t PyramidBuilder::RowsConsumedByRowSinks(int level) const {
  int64_t rows = levels_[level].announced_rows.load(std::memory_order_acquire);
  for (const PyramidSink* sink : row_sinks_) rows = std::min(rows, sink->RowsConsumed(level));
  return rows;
}

Status PyramidBuilder::WaitForSinks(int64_t max_pending_rows) {
  for (const PyramidSink* sink : sinks_) {
    if (!sink->reports_consumption()) return Status::Ok();
  }
  // Rows queued for delivery but not yet handed over (another worker held the sink lock)
  // would never be consumed: deliver them before waiting on the sinks.
  Deliver(/*blocking=*/true);
  const int64_t announced = levels_[0].announced_rows.load(std::memory_order_acquire);
  const int64_t ts = tile_size();
  const int64_t max_backlog =
      std::max<int64_t>(1, (max_pending_rows + ts - 1) / ts) * levels_[0].canvas->tiles_x();
  while (!failed_.load(std::memory_order_acquire)) {
    bool done = row_sinks_.empty() ||
                announced - std::min(announced, RowsConsumedByRowSinks(0)) <= max_pending_rows;
    for (const PyramidSink* sink : tile_sinks_) done = done && sink->backlog() <= max_backlog;
    if (done) break;
    ReleaseConsumed();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ReleaseConsumed();
  return failed_.load(std::memory_order_acquire) ? FirstError() : Status::Ok();
}

Status PyramidBuilder::WaitForTileSinks(int64_t max_backlog) {
  for (const PyramidSink* sink : tile_sinks_) {
    if (!sink->reports_consumption()) return Status::Ok();
  }
  Deliver(/*blocking=*/true);
  while (!failed_.load(std::memory_order_acquire)) {
    bool done = true;
    for (const PyramidSink* sink : tile_sinks_) done = done && sink->backlog() <= max_backlog;
    if (done) break;
    ReleaseConsumed();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ReleaseConsumed();
  return failed_.load(std::memory_order_acquire) ? FirstError() : Status::Ok();
}

Status PyramidBuilder::Finish() {
  if (finished_.exchange(true)) return Status::Internal("pyramid: Finish called twice");
  Deliver(/*blocking=*/true);
  if (failed_.load(std::memory_order_acquire)) return FirstError();

  const Level& base = levels_[0];
  const int64_t base_tiles = base.canvas->tiles_x() * base.canvas->tiles_y();
  if (base.tiles_done.load() != base_tiles) {
    int64_t first = 0;
    while (first < base_tiles && base.tile_state[first].load() != 0) ++first;
    const Status missing = Status::Internal(
        "pyramid: Finish with " + std::to_string(base_tiles - base.tiles_done.load()) + " of " +
        std::to_string(base_tiles) + " level-0 tiles not done, the first at (" +
        std::to_string(first % base.canvas->tiles_x()) + "," +
        std::to_string(first / base.canvas->tiles_x()) + ")");
    Fail(missing);
    return missing;
  }
  for (int k = 0; k < level_count(); ++k) {
    if (levels_[k].announced_rows.load() != levels_[k].canvas->height()) {
      const Status broken =
          Status::Internal("pyramid: level " + std::to_string(k) + " incomplete at Finish");
      Fail(broken);
      return broken;
    }
  }
  if (bad_releases_.load() != 0) {
    const Status broken = Status::Internal(
        "pyramid: " + std::to_string(bad_releases_.load()) +
        " Release() calls for tiles not announced, outside a level, or released twice");
    Fail(broken);
    return broken;
  }
  for (PyramidSink* sink : sinks_) {
    Status s = sink->Finish();
    if (!s.ok()) {
      Fail(s);
      return s;
    }
  }
  return Status::Ok();
}

Status PyramidBuilder::Read(int level, int64_t x, int64_t y, int64_t w, int64_t h,
                            void* out) const {
  if (level < 0 || level >= level_count()) {
    return Status::Internal("pyramid: read of level " + std::to_string(level) + " of " +
                            std::to_string(level_count()));
  }
  const Level& l = levels_[level];
  const TiledCanvas& canvas = *l.canvas;
  if (x < 0 || y < 0 || w < 1 || h < 1 || x + w > canvas.width() || y + h > canvas.height()) {
    return canvas.Read(x, y, w, h, out);  // reports the bad rectangle
  }
  const int64_t ts = tile_size();
  for (int64_t ty = y / ts; ty <= (y + h - 1) / ts; ++ty) {
    for (int64_t tx = x / ts; tx <= (x + w - 1) / ts; ++tx) {
      const uint8_t state = l.readable[ty * canvas.tiles_x() + tx].load(std::memory_order_acquire);
      if (state == kReadable) continue;
      return Status::Internal(
          "pyramid: read of [" + std::to_string(x) + ", " + std::to_string(x + w) + ") x [" +
          std::to_string(y) + ", " + std::to_string(y + h) + ") of level " + std::to_string(level) +
          (state == kPending ? " before tile (" : " after every sink released tile (") +
          std::to_string(tx) + "," + std::to_string(ty) + ")" +
          (state == kPending ? " was announced" : ""));
    }
  }
  return levels_[level].canvas->Read(x, y, w, h, out);
}

}  // namespace soffit
