// The per-pixel crack mask: the fitted segments of the crack blocks drawn at their width
// estimate, then cleaned morphologically — a closing that bridges the small gaps between
// neighbouring blocks' segments, and the removal of components too small to be a crack.
//
// Small components are judged by extent (the longer side of the bounding box), not area, so
// the clean-up of a window is exact for every pixel further than CleanupHalo() from the
// window's edge: the closing is exact there, and a component that reaches past the exact part
// of the window spans at least the halo, which is at least the minimum extent, so it is kept
// whether or not the window saw all of it. Edges of the window that are the canvas's own
// edges are not cut (`canvas_edge` flags), so a whole image is cleaned as one window.
//
// Thread safety: pure functions on caller buffers. Memory: a few window-sized buffers.
#pragma once

#include <cstdint>

#include "engine/crack/block_features.h"
#include "io/status.h"

namespace soffit {

struct CrackMaskOptions {
  int closing_radius_px = 2;  // disc radius of the closing; 0 = none
  int min_component_px = 24;  // extent below which a component is dropped; 0 = keep all

  Status Check() const;
  // Pixels of context a window needs each side for exact results in its interior.
  int CleanupHalo() const { return 2 * closing_radius_px + min_component_px + 2; }
};

// Draws `segment` (block-local coordinates of the block whose top-left canvas pixel is
// (block_x, block_y)) into the window whose top-left canvas pixel is (win_x, win_y): every
// pixel whose centre lies within max(0.5, width / 2) of the segment becomes 255.
void DrawCrackSegment(const CrackSegment& segment, float width_px, int64_t block_x, int64_t block_y,
                      int64_t win_x, int64_t win_y, uint8_t* window, int win_w, int win_h,
                      int64_t stride);

// How far past its block a drawn segment may reach.
inline int SegmentReach(float max_width_px) { return static_cast<int>(max_width_px / 2) + 2; }

struct WindowEdges {
  bool left = true, top = true, right = true, bottom = true;  // true: a canvas edge
};

// Closing and small-component removal of a window, in place (0 / 255).
void CleanCrackMask(uint8_t* window, int w, int h, int64_t stride, const CrackMaskOptions& options,
                    WindowEdges canvas_edge);

}  // namespace soffit
