#include "engine/render/seam_labels.h"

#include <cmath>

#include "engine/check.h"

namespace soffit {

SeamLabels::SeamLabels(int64_t canvas_width, int64_t canvas_height, int scale) : scale_(scale) {
  SOFFIT_CHECK(scale >= 1 && scale <= 256 && (scale & (scale - 1)) == 0,
               "seam label scale " << scale << " is not a power of two in [1, 256]");
  SOFFIT_CHECK(canvas_width >= 0 && canvas_height >= 0, "negative canvas");
  cells_x_ = (canvas_width + scale - 1) / scale;
  cells_y_ = (canvas_height + scale - 1) / scale;
  tiles_x_ = (cells_x_ + kTile - 1) / kTile;
  tiles_y_ = (cells_y_ + kTile - 1) / kTile;
  tiles_.resize(static_cast<size_t>(tiles_x_ * tiles_y_));
}

void SeamLabels::Set(int64_t cx, int64_t cy, int32_t label) {
  SOFFIT_CHECK(cx >= 0 && cy >= 0 && cx < cells_x_ && cy < cells_y_,
               "seam label cell (" << cx << ", " << cy << ") outside the layer");
  std::vector<int32_t>& t = tiles_[static_cast<size_t>((cy / kTile) * tiles_x_ + cx / kTile)];
  if (t.empty()) {
    if (label < 0) return;
    t.assign(static_cast<size_t>(kTile * kTile), -1);
  }
  t[static_cast<size_t>((cy % kTile) * kTile + cx % kTile)] = label;
}

int64_t SeamLabels::bytes() const {
  int64_t n = 0;
  for (const auto& t : tiles_) n += static_cast<int64_t>(t.size() * sizeof(int32_t));
  return n + static_cast<int64_t>(tiles_.size() * sizeof(tiles_[0]));
}

int64_t SeamLabels::MaxBytes(int64_t canvas_width, int64_t canvas_height, int scale) {
  const int64_t cx = (canvas_width + scale - 1) / scale, cy = (canvas_height + scale - 1) / scale;
  const int64_t tiles = ((cx + kTile - 1) / kTile) * ((cy + kTile - 1) / kTile);
  return tiles * (kTile * kTile * int64_t{sizeof(int32_t)} + int64_t{sizeof(std::vector<int32_t>)});
}

void SeamLabels::Apply(const PixelRect& rect, const std::vector<int>& images,
                       const std::vector<const uint8_t*>& valid, int32_t* owner) const {
  SOFFIT_CHECK(images.size() == valid.size(), "one validity mask per layer");
  const size_t layers = images.size();
  if (layers < 2 || tiles_.empty()) return;
  const double inv = 1.0 / scale_, offset = (scale_ - 1) / 2.0;
  for (int64_t j = 0; j < rect.height; ++j) {
    // Cell coordinates of the pixel centre: cell c's centre is at s c + (s - 1) / 2.
    const double v = (double(rect.y + j) - offset) * inv;
    const int64_t cy = static_cast<int64_t>(std::floor(v));
    const double fy = v - double(cy);
    for (int64_t i = 0; i < rect.width; ++i) {
      const size_t k = static_cast<size_t>(j * rect.width + i);
      int count = 0;
      for (size_t l = 0; l < layers && count < 2; ++l) count += valid[l][k] != 0;
      if (count < 2) continue;
      const double u = (double(rect.x + i) - offset) * inv;
      const int64_t cx = static_cast<int64_t>(std::floor(u));
      const double fx = u - double(cx);
      const int32_t label[4] = {at(cx, cy), at(cx + 1, cy), at(cx, cy + 1), at(cx + 1, cy + 1)};
      const double weight[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
      double best = 0;
      int best_layer = -1;
      for (size_t l = 0; l < layers; ++l) {
        if (valid[l][k] == 0) continue;
        double share = 0;
        for (int c = 0; c < 4; ++c) share += label[c] == images[l] ? weight[c] : 0.0;
        // Strictly greater: on a tie the earlier layer keeps it.
        if (share > best) {
          best = share;
          best_layer = static_cast<int>(l);
        }
      }
      if (best_layer >= 0) owner[k] = best_layer;
    }
  }
}

}  // namespace soffit
