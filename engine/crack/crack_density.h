// Crack density (the crack-detection paper, Section IV): at each canvas pixel, the share of a
// square window around it that lies in crack blocks, computed from summed-area tables of the
// block grid (tiled_summed_area_table.h) with four lookups per table and pixel; and its colour
// rendering, a perceptual colour map with a legend.
//
// Definition. With blocks of b pixels and a window of side W pixels (window_mm / mm per
// pixel), the window of pixel (x, y) holds the blocks whose centres lie in
// [x - W/2, x + W/2] x [y - W/2, y + W/2]; density = crack blocks / valid blocks among them
// (valid: blocks with image data), so windows cut by the canvas edge or by no-data are not
// diluted. It is a fraction in [0, 1]; crack blocks per square metre is that times
// 1 / (block side in metres)^2. The value depends only on the block grid, so it is the same
// whatever the tile size of the tables or of the output.
//
// Colour: viridis (perceptually uniform, colour-blind safe; a polynomial fit to matplotlib's
// table, within about 1% of it), density 0 at the dark end and `density_max` or more at the
// bright end; no-data pixels are transparent.
//
// Thread safety: pure functions over a const table. Memory: a tile's worth of lookups.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "engine/crack/tiled_summed_area_table.h"
#include "io/status.h"

namespace soffit {

struct DensityOptions {
  double window_mm = 300;
  double mm_per_pixel = 0.5;
  int block_size = 15;
  double density_max = 0.10;  // top of the colour scale

  int64_t window_px() const;
  Status Check() const;
};

// Density of every pixel of [x0, x0 + w) x [y0, y0 + h) into `out` (packed rows), from the
// tables of crack blocks and of valid blocks on the block grid.
Status DensityTile(const TiledSummedAreaTable& crack_blocks,
                   const TiledSummedAreaTable& valid_blocks, const DensityOptions& options,
                   int64_t x0, int64_t y0, int w, int h, float* out);

// The range of blocks [b0, b1) whose centres lie within the window of pixel `p` (one axis).
void WindowBlocks(int64_t p, const DensityOptions& options, int64_t* b0, int64_t* b1);

// Viridis at t in [0, 1], as 8-bit sRGB.
std::array<uint8_t, 3> Viridis(double t);
// RGBA of a density (alpha 0 for no data, i.e. density < 0).
std::array<uint8_t, 4> HeatmapColour(float density, double density_max);

// The legend: a colour bar PNG (`bar_png`, 512 x 32) and an SVG with the bar and its scale in
// per cent of the area and in crack blocks per square metre.
Status WriteDensityLegend(const std::filesystem::path& svg, const std::filesystem::path& bar_png,
                          const DensityOptions& options);

}  // namespace soffit
