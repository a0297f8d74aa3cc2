// From a crack mask to the pieces of its centre lines inside one tile: Zhang-Suen thinning,
// then tracing of the skeleton into pixel chains.
//
// Tracing classifies skeleton pixels by their crossing number (the 0 -> 1 transitions around
// the 8-neighbourhood): 1 is an end, 2 a line pixel, 3 or more a junction, so the staircases
// thinning leaves on diagonals count as line pixels. Chains run between ends, junctions and
// "open" pixels — skeleton pixels of the tile's core with a skeleton neighbour outside the
// core, where the crack continues into the next tile; crack_polylines.h joins pieces there.
// Closed loops with no end are traced as one closed piece.
//
// Tiling: the skeleton of a window is exact where the thinning could not see the window's
// edge (about the largest stroke half-width plus a few pixels in), so windows get the mask
// clean-up halo and pieces are traced in their core only.
//
// Thread safety: pure functions. Memory: a few window-sized buffers.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace soffit {

// Thins a 0 / non-zero window in place to a one-pixel-wide 8-connected skeleton (0 / 255).
// Pixels outside the window count as background.
void ThinZhangSuen(uint8_t* image, int w, int h, int64_t stride);

struct SkeletonPiece {
  std::vector<std::array<int64_t, 2>> pixels;  // canvas pixels, in order along the piece
  double width_sum = 0;                        // sum of the width estimates at its pixels, px
  bool open_front = false;                     // pixels.front() continues into another tile
  bool open_back = false;                      // pixels.back() continues into another tile
  bool closed = false;                         // a loop: back() neighbours front()
};

// Traces the skeleton pixels inside the core [cx0, cx1) x [cy0, cy1) (window coordinates) of
// a skeleton window whose top-left pixel is canvas (win_x, win_y). `width` (optional, window
// sized, row stride `w`) gives a crack width estimate per pixel.
std::vector<SkeletonPiece> TraceSkeleton(const uint8_t* skeleton, const float* width, int w, int h,
                                         int64_t stride, int64_t win_x, int64_t win_y, int cx0,
                                         int cy0, int cx1, int cy1);

}  // namespace soffit
