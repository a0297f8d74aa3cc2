#include "tiles/tiled_canvas.h"

#include <algorithm>
#include <cstring>

namespace soffit {

Status CanvasSpec::Check() const {
  const std::string where = "canvas '" + name + "': ";
  if (width <= 0 || height <= 0) {
    return Status::Invalid(where + "size: must be positive, got " + std::to_string(width) + "x" +
                           std::to_string(height));
  }
  if (channels < 1 || channels > 4) {
    return Status::Invalid(where + "channels: must be 1..4, got " + std::to_string(channels));
  }
  if (tile_size < 2 || tile_size % 2 != 0 || tile_size > 65536) {
    return Status::Invalid(where + "tile_size: must be even and in [2, 65536], got " +
                           std::to_string(tile_size));
  }
  if (level < 0 || static_cast<uint32_t>(level) > TileKey::kMaxLevel) {
    return Status::Invalid(where + "level: must be in [0, " + std::to_string(TileKey::kMaxLevel) +
                           "], got " + std::to_string(level));
  }
  if (tiles_x() > int64_t{TileKey::kMaxCoord} + 1 || tiles_y() > int64_t{TileKey::kMaxCoord} + 1) {
    return Status::Invalid(where + "size: " + std::to_string(width) + "x" + std::to_string(height) +
                           " needs more than 2^" + std::to_string(TileKey::kCoordBits) +
                           " tiles per side at tile size " + std::to_string(tile_size));
  }
  return Status::Ok();
}

Result<std::unique_ptr<TiledCanvas>> TiledCanvas::Create(TileCache* cache, CanvasSpec spec,
                                                         TileFillFn fill) {
  SOFFIT_RETURN_IF_ERROR(spec.Check());
  TileLayerOptions layer;
  layer.name = spec.name;
  layer.tile_bytes = spec.tile_bytes();
  layer.fill = std::move(fill);
  Result<uint32_t> id = cache->RegisterLayer(std::move(layer));
  if (!id.ok()) return id.status();
  return std::unique_ptr<TiledCanvas>(new TiledCanvas(cache, std::move(spec), *id));
}

TiledCanvas::TiledCanvas(TileCache* cache, CanvasSpec spec, uint32_t layer)
    : cache_(cache), spec_(std::move(spec)), bpp_(spec_.bytes_per_pixel()), layer_(layer) {}

TiledCanvas::~TiledCanvas() {
  // A destructor cannot report; a failure here means a handle outlived its canvas, which the
  // cache reports by keeping the layer retired.
  (void)cache_->DropLayer(layer_);
}

int64_t TiledCanvas::TileWidth(int64_t tx) const {
  return std::min<int64_t>(tile_size(), width() - tx * tile_size());
}

int64_t TiledCanvas::TileHeight(int64_t ty) const {
  return std::min<int64_t>(tile_size(), height() - ty * tile_size());
}

TileKey TiledCanvas::KeyOf(int64_t tx, int64_t ty) const {
  return TileKey{layer_, static_cast<uint32_t>(spec_.level), static_cast<uint32_t>(tx),
                 static_cast<uint32_t>(ty)};
}

Result<TileHandle> TiledCanvas::AcquireTile(int64_t tx, int64_t ty, TileAccess access) const {
  if (tx < 0 || ty < 0 || tx >= tiles_x() || ty >= tiles_y()) {
    return Status::Internal("canvas '" + spec_.name + "': tile (" + std::to_string(tx) + "," +
                            std::to_string(ty) + ") outside its " + std::to_string(tiles_x()) +
                            "x" + std::to_string(tiles_y()) + " tiles");
  }
  return cache_->Acquire(KeyOf(tx, ty), access);
}

Status TiledCanvas::CheckInside(int64_t x, int64_t y, int64_t w, int64_t h,
                                const char* what) const {
  if (w < 0 || h < 0 || x < 0 || y < 0 || x + w > width() || y + h > height()) {
    return Status::Internal("canvas '" + spec_.name + "': " + what + " of " + std::to_string(w) +
                            "x" + std::to_string(h) + " at (" + std::to_string(x) + "," +
                            std::to_string(y) + ") outside the " + std::to_string(width()) + "x" +
                            std::to_string(height()) + " canvas");
  }
  return Status::Ok();
}

Status TiledCanvas::Read(int64_t x, int64_t y, int64_t w, int64_t h, void* out,
                         int64_t stride) const {
  SOFFIT_RETURN_IF_ERROR(CheckInside(x, y, w, h, "read"));
  if (w == 0 || h == 0) return Status::Ok();
  if (stride == 0) stride = w * bpp_;
  const int64_t ts = tile_size();
  auto* dst = static_cast<std::byte*>(out);
  for (int64_t ty = y / ts; ty <= (y + h - 1) / ts; ++ty) {
    const int64_t y0 = std::max(y, ty * ts);
    const int64_t y1 = std::min(y + h, (ty + 1) * ts);
    for (int64_t tx = x / ts; tx <= (x + w - 1) / ts; ++tx) {
      const int64_t x0 = std::max(x, tx * ts);
      const int64_t x1 = std::min(x + w, (tx + 1) * ts);
      Result<TileHandle> tile = AcquireTile(tx, ty, TileAccess::kRead);
      if (!tile.ok()) return tile.status();
      const std::byte* src = tile->data();
      const size_t row_bytes = static_cast<size_t>((x1 - x0) * bpp_);
      for (int64_t yy = y0; yy < y1; ++yy) {
        std::memcpy(dst + (yy - y) * stride + (x0 - x) * bpp_,
                    src + (yy - ty * ts) * tile_stride() + (x0 - tx * ts) * bpp_, row_bytes);
      }
    }
  }
  return Status::Ok();
}

Status TiledCanvas::Write(int64_t x, int64_t y, int64_t w, int64_t h, const void* in,
                          int64_t stride) {
  SOFFIT_RETURN_IF_ERROR(CheckInside(x, y, w, h, "write"));
  if (w == 0 || h == 0) return Status::Ok();
  if (stride == 0) stride = w * bpp_;
  const int64_t ts = tile_size();
  const auto* src = static_cast<const std::byte*>(in);
  for (int64_t ty = y / ts; ty <= (y + h - 1) / ts; ++ty) {
    const int64_t y0 = std::max(y, ty * ts);
    const int64_t y1 = std::min(y + h, ty * ts + TileHeight(ty));
    for (int64_t tx = x / ts; tx <= (x + w - 1) / ts; ++tx) {
      const int64_t x0 = std::max(x, tx * ts);
      const int64_t x1 = std::min(x + w, tx * ts + TileWidth(tx));
      // A tile covered whole need not be loaded (a fill or a re-read would be wasted).
      const bool whole = x0 == tx * ts && x1 == tx * ts + TileWidth(tx) && y0 == ty * ts &&
                         y1 == ty * ts + TileHeight(ty);
      Result<TileHandle> tile =
          AcquireTile(tx, ty, whole ? TileAccess::kOverwrite : TileAccess::kWrite);
      if (!tile.ok()) return tile.status();
      std::byte* dst = tile->mutable_data();
      if (whole && (TileWidth(tx) < ts || TileHeight(ty) < ts)) {
        std::memset(dst, 0, static_cast<size_t>(tile->size()));  // keep the padding zero
      }
      const size_t row_bytes = static_cast<size_t>((x1 - x0) * bpp_);
      for (int64_t yy = y0; yy < y1; ++yy) {
        std::memcpy(dst + (yy - ty * ts) * tile_stride() + (x0 - tx * ts) * bpp_,
                    src + (yy - y) * stride + (x0 - x) * bpp_, row_bytes);
      }
    }
  }
  return Status::Ok();
}

Status TiledCanvas::ReadHalo(int64_t x, int64_t y, int64_t w, int64_t h, EdgeMode mode, void* out,
                             int64_t stride) const {
  if (w < 0 || h < 0) return Status::Internal("canvas '" + spec_.name + "': negative halo read");
  if (w == 0 || h == 0) return Status::Ok();
  if (stride == 0) stride = w * bpp_;
  auto* dst = static_cast<std::byte*>(out);
  auto row = [&](int64_t oy) { return dst + oy * stride; };

  // Output columns [ox0, ox1) and rows [oy0, oy1) are inside the canvas.
  const int64_t ox0 = std::clamp<int64_t>(-x, 0, w);
  const int64_t ox1 = std::clamp<int64_t>(width() - x, 0, w);
  const int64_t oy0 = std::clamp<int64_t>(-y, 0, h);
  const int64_t oy1 = std::clamp<int64_t>(height() - y, 0, h);

  if (mode == EdgeMode::kZero) {
    for (int64_t oy = 0; oy < h; ++oy) std::memset(row(oy), 0, static_cast<size_t>(w * bpp_));
    if (ox0 >= ox1 || oy0 >= oy1) return Status::Ok();
    return Read(x + ox0, y + oy0, ox1 - ox0, oy1 - oy0, row(oy0) + ox0 * bpp_, stride);
  }

  // Clamp. Read the source columns/rows that clamping maps onto, then replicate outwards.
  // When the rectangle misses the canvas on one axis, that axis reads the one edge line
  // nearest to it into the output's first (or last) line.
  int64_t sx0, sx1, dx0;  // source columns [sx0, sx1) land at output column dx0
  if (ox0 < ox1) {
    sx0 = x + ox0, sx1 = x + ox1, dx0 = ox0;
  } else if (x >= width()) {
    sx0 = width() - 1, sx1 = width(), dx0 = 0;
  } else {
    sx0 = 0, sx1 = 1, dx0 = w - 1;
  }
  int64_t sy0, sy1, dy0;
  if (oy0 < oy1) {
    sy0 = y + oy0, sy1 = y + oy1, dy0 = oy0;
  } else if (y >= height()) {
    sy0 = height() - 1, sy1 = height(), dy0 = 0;
  } else {
    sy0 = 0, sy1 = 1, dy0 = h - 1;
  }
  const int64_t nx = sx1 - sx0, ny = sy1 - sy0;
  SOFFIT_RETURN_IF_ERROR(Read(sx0, sy0, nx, ny, row(dy0) + dx0 * bpp_, stride));
  for (int64_t oy = dy0; oy < dy0 + ny; ++oy) {
    std::byte* r = row(oy);
    for (int64_t ox = 0; ox < dx0; ++ox) std::memcpy(r + ox * bpp_, r + dx0 * bpp_, bpp_);
    for (int64_t ox = dx0 + nx; ox < w; ++ox) {
      std::memcpy(r + ox * bpp_, r + (dx0 + nx - 1) * bpp_, bpp_);
    }
  }
  const size_t row_bytes = static_cast<size_t>(w * bpp_);
  for (int64_t oy = 0; oy < dy0; ++oy) std::memcpy(row(oy), row(dy0), row_bytes);
  for (int64_t oy = dy0 + ny; oy < h; ++oy) std::memcpy(row(oy), row(dy0 + ny - 1), row_bytes);
  return Status::Ok();
}

}  // namespace soffit
