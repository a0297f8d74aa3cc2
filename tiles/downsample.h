// Downsample2x2: the pyramid's reduction filter, one output tile from the 2x2 tiles beneath.
//
// Filter: a 2x2 box mean (what vips's default pyramid shrink does). Output pixel (x, y) of
// level k+1 averages level-k pixels (2x, 2y), (2x+1, 2y), (2x, 2y+1), (2x+1, 2y+1); at the
// far edge of an odd-sized level the missing column/row is replaced by the last one (edge
// replication), which is why level k+1 is ceil(w/2) x ceil(h/2). The box is the mean over
// the footprint of the output pixel, so it anti-aliases (nearest-neighbour would not), and it
// keeps flat regions exactly flat.
//
// Rounding, exact and deterministic: integers average as (a + b + c + d + 2) / 4 (round half
// up, in integer arithmetic); floats as ((a + b) + (c + d)) * 0.25f, always in that order.
//
// Alpha (when `alpha` is set; the last channel is alpha, 0 meaning no data): the output alpha
// is the plain mean of the four alphas, and each colour channel is the alpha-weighted mean
// sum(c_i * a_i) / sum(a_i) — rounded half up in integer arithmetic for integer samples —
// or 0 when all four alphas are 0. So no-data pixels next to data do not darken the edge,
// and four equal alphas give exactly the unweighted mean.
//
// Thread safety: a pure function of its inputs; rows may be computed by different threads.
#pragma once

#include <cstddef>
#include <cstdint>

#include "io/pyramid_sink.h"

namespace soffit {

// The 2x2 block of level-k tiles under one level-(k+1) tile.
struct DownsampleQuad {
  // src[row][col]: tile_size x tile_size pixel tiles, rows tile_size * bpp bytes apart;
  // nullptr where the block reaches past the level (never read then).
  const std::byte* src[2][2] = {{nullptr, nullptr}, {nullptr, nullptr}};
  // Level-k pixels inside the block, counted from its top-left corner: at most 2 * tile_size.
  int64_t src_width = 0;
  int64_t src_height = 0;
};

struct DownsampleFormat {
  int tile_size = 256;  // even
  int channels = 3;
  SampleType sample = SampleType::kUint8;
  bool alpha = false;  // the last channel is alpha (only meaningful for 2 or 4 channels)
};

// Computes rows [row_begin, row_end) of the output tile `dst` (tile_size x tile_size pixels).
// Output pixels outside ceil(src_width / 2) x ceil(src_height / 2) are set to zero, so the
// whole tile, padding included, is written.
void Downsample2x2(const DownsampleQuad& quad, const DownsampleFormat& format, std::byte* dst,
                   int row_begin, int row_end);

}  // namespace soffit
