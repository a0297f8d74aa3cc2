#include "io/tile_grid_tracker.h"

#include <algorithm>
#include <string>

namespace soffit {
namespace {

int64_t FloorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

}  // namespace

TileGridTracker::TileGridTracker(int grid,
                                 const std::vector<std::pair<int64_t, int64_t>>& level_sizes)
    : grid_(std::max(1, grid)), grid_levels_(level_sizes.size()) {
  for (size_t k = 0; k < level_sizes.size(); ++k) {
    GridLevel& g = grid_levels_[k];
    g.width = level_sizes[k].first;
    g.height = level_sizes[k].second;
    g.tiles_x = (g.width + grid_ - 1) / grid_;
    g.tiles_y = (g.height + grid_ - 1) / grid_;
    const size_t n = static_cast<size_t>(g.tiles_x * g.tiles_y);
    g.refs.reset(new std::atomic<int32_t>[n]);
    for (size_t i = 0; i < n; ++i) g.refs[i].store(0, std::memory_order_relaxed);
    g.seen.assign(n, 0);
  }
}

TileGridTracker::Span TileGridTracker::Cover(const Output& o, int64_t col, int64_t row) const {
  const GridLevel& g = grid_levels_[static_cast<size_t>(o.level)];
  const int64_t x0 = std::max<int64_t>(0, col * o.tile_size - o.overlap);
  const int64_t y0 = std::max<int64_t>(0, row * o.tile_size - o.overlap);
  const int64_t x1 = std::min(g.width, (col + 1) * o.tile_size + o.overlap);
  const int64_t y1 = std::min(g.height, (row + 1) * o.tile_size + o.overlap);
  return {x0 / grid_, (x1 - 1) / grid_, y0 / grid_, (y1 - 1) / grid_};
}

TileGridTracker::Span TileGridTracker::OutputsOver(const Output& o, int64_t tx,
                                                   int64_t ty) const {
  const GridLevel& g = grid_levels_[static_cast<size_t>(o.level)];
  const int64_t gx0 = tx * grid_, gy0 = ty * grid_;
  const int64_t gx1 = std::min(g.width, gx0 + grid_), gy1 = std::min(g.height, gy0 + grid_);
  // Output tiles whose (overlap-widened) span meets [gx0, gx1) x [gy0, gy1).
  return {std::max<int64_t>(0, FloorDiv(gx0 - o.overlap, o.tile_size)),
          std::min(o.cols - 1, (gx1 - 1 + o.overlap) / o.tile_size),
          std::max<int64_t>(0, FloorDiv(gy0 - o.overlap, o.tile_size)),
          std::min(o.rows - 1, (gy1 - 1 + o.overlap) / o.tile_size)};
}

void TileGridTracker::WaitingOutputs(int level, int64_t tx, int64_t ty,
                                     std::vector<OutputTile>* waiting) const {
  const GridLevel& g = grid_levels_[static_cast<size_t>(level)];
  for (const int id : g.outputs) {
    const Output& o = outputs_[static_cast<size_t>(id)];
    const Span s = OutputsOver(o, tx, ty);
    for (int64_t row = s.y0; row <= s.y1; ++row) {
      for (int64_t col = s.x0; col <= s.x1; ++col) {
        if (o.need[static_cast<size_t>(row * o.cols + col)] > 0) waiting->push_back({id, col, row});
      }
    }
  }
}

int TileGridTracker::AddOutput(int level, int tile_size, int overlap) {
  GridLevel& g = grid_levels_[static_cast<size_t>(level)];
  Output o;
  o.level = level;
  o.tile_size = tile_size;
  o.overlap = overlap;
  o.cols = (g.width + tile_size - 1) / tile_size;
  o.rows = (g.height + tile_size - 1) / tile_size;
  o.need.resize(static_cast<size_t>(o.cols * o.rows));
  for (int64_t row = 0; row < o.rows; ++row) {
    for (int64_t col = 0; col < o.cols; ++col) {
      const Span s = Cover(o, col, row);
      o.need[static_cast<size_t>(row * o.cols + col)] =
          static_cast<int32_t>((s.x1 - s.x0 + 1) * (s.y1 - s.y0 + 1));
      for (int64_t gy = s.y0; gy <= s.y1; ++gy) {
        for (int64_t gx = s.x0; gx <= s.x1; ++gx) {
          g.refs[gy * g.tiles_x + gx].fetch_add(1, std::memory_order_relaxed);
        }
      }
    }
  }
  outstanding_ += o.cols * o.rows;
  const int id = static_cast<int>(outputs_.size());
  outputs_.push_back(std::move(o));
  g.outputs.push_back(id);
  return id;
}

Status TileGridTracker::GridTileReady(const std::string& who, int level, int64_t tx, int64_t ty,
                                      std::vector<OutputTile>* ready, bool* unused) {
  if (level < 0 || level >= static_cast<int>(grid_levels_.size())) {
    return Status::Internal(who + ": TileReady(): no level " + std::to_string(level));
  }
  GridLevel& g = grid_levels_[static_cast<size_t>(level)];
  const std::string tile = "tile (" + std::to_string(tx) + "," + std::to_string(ty) +
                           ") of level " + std::to_string(level);
  if (tx < 0 || ty < 0 || tx >= g.tiles_x || ty >= g.tiles_y) {
    return Status::Internal(who + ": TileReady(): " + tile + " is outside its " +
                            std::to_string(g.tiles_x) + "x" + std::to_string(g.tiles_y) + " tiles");
  }
  const int64_t index = ty * g.tiles_x + tx;
  if (g.seen[static_cast<size_t>(index)]++ != 0) {
    return Status::Internal(who + ": TileReady(): " + tile + " announced twice");
  }
  *unused = g.refs[index].load(std::memory_order_relaxed) == 0;
  for (const int id : g.outputs) {
    Output& o = outputs_[static_cast<size_t>(id)];
    const Span s = OutputsOver(o, tx, ty);
    for (int64_t row = s.y0; row <= s.y1; ++row) {
      for (int64_t col = s.x0; col <= s.x1; ++col) {
        if (--o.need[static_cast<size_t>(row * o.cols + col)] == 0) {
          ready->push_back({id, col, row});
          --outstanding_;
        }
      }
    }
  }
  return Status::Ok();
}

}  // namespace soffit
