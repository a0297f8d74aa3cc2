// Multi-band (Burt-Adelson) blending of one canvas region: the pure function every canvas tile
// is blended by, in `soffit render` and `soffit blend` alike.
//
// Each layer is a warped image over the region with a seam weight (1 where the layer owns the
// pixel, 0 elsewhere; owners form a partition of the covered pixels) and a validity mask (where
// the layer has data at all). The result is
//     sum over bands b of  sum_k Lap_b(I_k) * G_b(w_k) / sum_k G_b(w_k)
// collapsed, where Lap_b is the layer's Laplacian pyramid and G_b the Gaussian pyramid of its
// seam weight: low frequencies blend over wide transitions, high ones over narrow ones, so
// seams vanish without ghosting.
//
// Tile independence: the pyramid grids are anchored to absolute canvas coordinates, so a
// region's origin must be a multiple of 2^bands (checked), and a pixel's result depends only
// on inputs within Halo(bands) pixels of it. A caller that blends a tile with at least that
// halo around it gets the same pixels whatever the tile size and wherever tile borders fall.
//
// Undefined pixels (valid == 0) never leak in: they are filled from their valid neighbours
// before the pyramids are built, so footprint edges get no dark fringe.
//
// Thread safety: Blend() is const and reentrant; per-call scratch only. Memory: about
// (layers + 2) x 4/3 x the region's pixel count x 4 floats of scratch per call.
#pragma once

#include <cstdint>
#include <vector>

#include "io/status.h"

namespace soffit {

struct BlendLayer {
  const float* rgb = nullptr;      // 3 floats per pixel, row-major, width x height
  const float* weight = nullptr;   // seam weight per pixel, in [0, 1]
  const uint8_t* valid = nullptr;  // 1 where the layer has data
};

struct MultiBandOptions {
  int bands = 5;  // pyramid levels below full resolution (0: plain weighted average)
  Status Check() const;
};

// Bands for an overlap of `overlap_px` pixels: the coarsest band's transition (about
// 2^bands pixels) should fit in the overlap. At least 1, at most 10.
int BandsForOverlap(double overlap_px);

// Pixels of context a result pixel depends on, for `bands` bands.
int BlendHalo(int bands);

class MultiBandBlender {
 public:
  explicit MultiBandBlender(const MultiBandOptions& options);  // throws StatusError if bad

  // Blends `layers` over the region [origin_x, origin_x + width) x [origin_y, ...), whose
  // origin must be a multiple of 2^bands. Writes 3 floats per pixel to `out_rgb` and the
  // coverage (1 where some layer is valid, else 0) to `out_alpha` (may be null).
  void Blend(int64_t origin_x, int64_t origin_y, int width, int height,
             const std::vector<BlendLayer>& layers, float* out_rgb, float* out_alpha) const;

  const MultiBandOptions& options() const { return options_; }

 private:
  MultiBandOptions options_;
};

}  // namespace soffit
