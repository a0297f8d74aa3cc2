// The per-pixel planes the STRUM crack features read (the crack-detection paper, Section II):
// intensity, gradient magnitude, Laplacian pyramid levels 1-3 brought back to full resolution,
// and the "pyramid value", the mean of those three levels at each pixel.
//
// Definition, so that a canvas processed tile by tile gives exactly what it gives whole:
//   - the input is the canvas extended past its edges by clamping (nearest edge pixel);
//   - G0 is that grey image, G(k+1) = REDUCE(Gk) with the separable 5-tap binomial kernel
//     [1 4 6 4 1] / 16 at even samples (Burt and Adelson), the sampling grid anchored at the
//     canvas origin; Lk = Gk - EXPAND(G(k+1)), EXPAND the matching interpolation (even outputs
//     (1 6 1) / 8, odd outputs (1 1) / 2);
//   - level k at full resolution is EXPAND applied k times to Lk.
// A region whose origin is a multiple of kCrackPyramidAlign canvas pixels, computed with a halo
// of at least kCrackHalo pixels on every side, therefore holds exact values for every pixel
// further than kCrackHalo from its border (the code is plain scalar arithmetic in a fixed
// order, so the floats are the same bit for bit whatever the tiling).
//
// Thread safety: plain values; ComputeCrackPlanes is a pure function. Memory: six float planes
// of the region (24 bytes per pixel) plus a third of that for the coarse levels while it runs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace soffit {

// Region origins and sizes must be multiples of this (the 4 REDUCE steps behind level 3).
constexpr int kCrackPyramidAlign = 16;
// Pixels of context each side of what a stage keeps. Level 3 at full resolution depends on
// inputs up to 62 px away; the width profiles of a block read up to 12 px past the block.
constexpr int kCrackHalo = 80;

struct FloatPlane {
  int width = 0;
  int height = 0;
  std::vector<float> values;  // row-major, width * height

  FloatPlane() = default;
  FloatPlane(int w, int h) : width(w), height(h), values(static_cast<std::size_t>(w) * h, 0.f) {}
  float at(int x, int y) const { return values[static_cast<std::size_t>(y) * width + x]; }
  float& at(int x, int y) { return values[static_cast<std::size_t>(y) * width + x]; }
  float* row(int y) { return values.data() + static_cast<std::size_t>(y) * width; }
  const float* row(int y) const { return values.data() + static_cast<std::size_t>(y) * width; }
};

struct CrackPlanes {
  FloatPlane intensity;  // grey, 0..255
  FloatPlane gradient;   // |central-difference gradient| of intensity
  FloatPlane level[3];   // Laplacian levels 1, 2, 3, expanded to full resolution
  FloatPlane pyramid;    // (level[0] + level[1] + level[2]) / 3

  int width() const { return intensity.width; }
  int height() const { return intensity.height; }
};

// The Laplacian pyramid building blocks, exposed for tests. Sizes of REDUCE's output are
// ceil(w / 2) x ceil(h / 2); EXPAND's output is out_w x out_h (2w or 2w - 1).
FloatPlane PyramidReduce(const FloatPlane& in);
FloatPlane PyramidExpand(const FloatPlane& in, int out_w, int out_h);

// All planes of a grey region (values 0..255, rows `stride` floats apart). Width and height
// must be multiples of kCrackPyramidAlign (checked).
CrackPlanes ComputeCrackPlanes(const float* grey, int width, int height, int64_t stride);

}  // namespace soffit
