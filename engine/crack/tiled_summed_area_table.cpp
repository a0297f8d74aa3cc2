#include "engine/crack/tiled_summed_area_table.h"

#include <algorithm>
#include <map>
#include <vector>

namespace soffit {
namespace {

// Offsets, in doubles, of the parts of a tile's storage.
struct TileLayout {
  int t;
  size_t P(int64_t i, int64_t j) const { return static_cast<size_t>(j * t + i); }
  size_t Top(int64_t i) const { return static_cast<size_t>(t) * t + i; }
  size_t Left(int64_t j) const { return static_cast<size_t>(t) * t + t + j; }
  size_t Corner() const { return static_cast<size_t>(t) * t + 2 * t; }
  size_t Count() const { return Corner() + 1; }
};

}  // namespace

TiledSummedAreaTable::TiledSummedAreaTable(TileCache* cache, uint32_t layer, int64_t width,
                                           int64_t height, int tile)
    : cache_(cache),
      layer_(layer),
      width_(width),
      height_(height),
      tile_(tile),
      tiles_x_((width + tile - 1) / tile),
      tiles_y_((height + tile - 1) / tile) {}

TiledSummedAreaTable::~TiledSummedAreaTable() { (void)cache_->DropLayer(layer_); }

TileKey TiledSummedAreaTable::Key(int64_t tx, int64_t ty) const {
  return TileKey{layer_, 0, static_cast<uint32_t>(tx), static_cast<uint32_t>(ty)};
}
int64_t TiledSummedAreaTable::TileW(int64_t tx) const {
  return std::min<int64_t>(tile_, width_ - tx * tile_);
}
int64_t TiledSummedAreaTable::TileH(int64_t ty) const {
  return std::min<int64_t>(tile_, height_ - ty * tile_);
}

Result<std::unique_ptr<TiledSummedAreaTable>> TiledSummedAreaTable::Build(
    TileCache* cache, int64_t width, int64_t height, int tile_size, const CellReader& cells) {
  if (width < 1 || height < 1 || tile_size < 1 || tile_size > 4096) {
    return Status::Invalid("summed-area table: bad size " + std::to_string(width) + "x" +
                           std::to_string(height) + " / tile " + std::to_string(tile_size));
  }
  if ((width + tile_size - 1) / tile_size > TileKey::kMaxCoord ||
      (height + tile_size - 1) / tile_size > TileKey::kMaxCoord) {
    return Status::Invalid("summed-area table: too many tiles");
  }
  TileLayerOptions layer;
  layer.name = "crack summed-area table";
  layer.tile_bytes = static_cast<int64_t>(TileLayout{tile_size}.Count() * sizeof(double));
  Result<uint32_t> id = cache->RegisterLayer(std::move(layer));
  if (!id.ok()) return id.status();
  std::unique_ptr<TiledSummedAreaTable> table(
      new TiledSummedAreaTable(cache, *id, width, height, tile_size));
  std::vector<double> values(static_cast<size_t>(tile_size) * tile_size);
  for (int64_t ty = 0; ty < table->tiles_y_; ++ty) {
    for (int64_t tx = 0; tx < table->tiles_x_; ++tx) {
      SOFFIT_RETURN_IF_ERROR(table->BuildTile(tx, ty, cells, &values));
    }
  }
  return table;
}

Status TiledSummedAreaTable::BuildTile(int64_t tx, int64_t ty, const CellReader& cells,
                                       std::vector<double>* values) {
  const TileLayout L{tile_};
  const int64_t w = TileW(tx), h = TileH(ty);
  SOFFIT_RETURN_IF_ERROR(
      cells(tx * tile_, ty * tile_, static_cast<int>(w), static_cast<int>(h), values->data()));
  Result<TileHandle> out = cache_->Acquire(Key(tx, ty), TileAccess::kOverwrite);
  if (!out.ok()) return out.status();
  double* d = reinterpret_cast<double*>(out->mutable_data());
  std::fill(d, d + L.Count(), 0.0);
  // Local inclusive prefix sums.
  for (int64_t j = 0; j < h; ++j) {
    double row = 0;
    for (int64_t i = 0; i < w; ++i) {
      row += (*values)[static_cast<size_t>(j * w + i)];
      d[L.P(i, j)] = row + (j > 0 ? d[L.P(i, j - 1)] : 0.0);
    }
  }
  if (ty > 0) {
    Result<TileHandle> above = cache_->Acquire(Key(tx, ty - 1), TileAccess::kRead);
    if (!above.ok()) return above.status();
    const double* a = reinterpret_cast<const double*>(above->data());
    const int64_t ah = TileH(ty - 1);
    for (int64_t i = 0; i < w; ++i) d[L.Top(i)] = a[L.Top(i)] + a[L.P(i, ah - 1)];
  }
  if (tx > 0) {
    Result<TileHandle> left = cache_->Acquire(Key(tx - 1, ty), TileAccess::kRead);
    if (!left.ok()) return left.status();
    const double* l = reinterpret_cast<const double*>(left->data());
    const int64_t lw = TileW(tx - 1);
    for (int64_t j = 0; j < h; ++j) d[L.Left(j)] = l[L.Left(j)] + l[L.P(lw - 1, j)];
    d[L.Corner()] = l[L.Corner()] + l[L.Top(lw - 1)];
  }
  return Status::Ok();
}

Result<double> TiledSummedAreaTable::PrefixSum(int64_t x, int64_t y) const {
  double v = 0;
  const int64_t xs[1] = {x}, ys[1] = {y};
  SOFFIT_RETURN_IF_ERROR(PrefixSums(xs, ys, &v));
  return v;
}

Result<double> TiledSummedAreaTable::WindowSum(int64_t x0, int64_t y0, int64_t x1,
                                               int64_t y1) const {
  x0 = std::clamp<int64_t>(x0, 0, width_);
  x1 = std::clamp<int64_t>(x1, 0, width_);
  y0 = std::clamp<int64_t>(y0, 0, height_);
  y1 = std::clamp<int64_t>(y1, 0, height_);
  if (x1 <= x0 || y1 <= y0) return 0.0;
  const int64_t xs[2] = {x0, x1}, ys[2] = {y0, y1};
  double s[4];
  SOFFIT_RETURN_IF_ERROR(PrefixSums(xs, ys, s));
  return s[3] - s[2] - s[1] + s[0];
}

Status TiledSummedAreaTable::PrefixSums(std::span<const int64_t> xs, std::span<const int64_t> ys,
                                        double* out) const {
  const TileLayout L{tile_};
  // Group the lookups by tile so each tile is pinned once.
  std::map<std::pair<int64_t, int64_t>, std::vector<std::pair<size_t, size_t>>> by_tile;
  for (size_t j = 0; j < ys.size(); ++j) {
    const int64_t y = std::clamp<int64_t>(ys[j], 0, height_);
    for (size_t i = 0; i < xs.size(); ++i) {
      const int64_t x = std::clamp<int64_t>(xs[i], 0, width_);
      if (x == 0 || y == 0) {
        out[j * xs.size() + i] = 0;
        continue;
      }
      by_tile[{(x - 1) / tile_, (y - 1) / tile_}].push_back({i, j});
    }
  }
  for (const auto& [t, lookups] : by_tile) {
    Result<TileHandle> h = cache_->Acquire(Key(t.first, t.second), TileAccess::kRead);
    if (!h.ok()) return h.status();
    const double* d = reinterpret_cast<const double*>(h->data());
    for (const auto& [i, j] : lookups) {
      const int64_t x = std::clamp<int64_t>(xs[i], 0, width_) - 1;
      const int64_t y = std::clamp<int64_t>(ys[j], 0, height_) - 1;
      const int64_t li = x - t.first * tile_, lj = y - t.second * tile_;
      out[j * xs.size() + i] = d[L.Corner()] + d[L.Top(li)] + d[L.Left(lj)] + d[L.P(li, lj)];
    }
  }
  return Status::Ok();
}

}  // namespace soffit
