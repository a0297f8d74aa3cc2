// Band-limited fractal value noise on the survey plane.
//
// A NoiseField is a sum of octaves of value noise (random lattice values, quintic
// interpolation), each octave rotated and offset by the seed so lattice axes never line up.
// Sampling takes the pixel footprint on the plane: an octave whose wavelength comes near the
// Nyquist limit of that footprint fades out, so an image of the field does not alias whatever
// its resolution (the anti-aliasing of the synthetic texture rests on this and on coverage).
//
// Thread safety: immutable after construction; Sample() is pure and may run on any number of
// threads. Memory: a few dozen bytes per octave.
#pragma once

#include <cstdint>
#include <vector>

namespace soffit {

class NoiseField {
 public:
  NoiseField() = default;
  // Octaves from `longest_m` down to no shorter than `shortest_m` wavelength, halving each
  // time; octave i has amplitude persistence^i and the amplitudes sum to one. `stretch` > 1
  // makes features that many times longer along u than along v (wood grain of formwork).
  NoiseField(uint64_t seed, double longest_m, double shortest_m, double persistence = 0.5,
             double stretch = 1.0);

  // Roughly in [-0.6, 0.6] (value noise rarely reaches its lattice extremes); zero mean.
  // `footprint_m` is the side of the area a sample stands for (a pixel on the plane).
  double Sample(double u, double v, double footprint_m) const;

  int octave_count() const { return static_cast<int>(octaves_.size()); }

 private:
  struct Octave {
    double a, b, c, d;  // rotation scaled by frequency: lattice = [a b; c d] * (u, v) + offset
    double ou, ov;      // lattice offset
    double wavelength_m;
    double amplitude;
    uint32_t seed;
  };
  std::vector<Octave> octaves_;
};

// floor() as an integer without a libm call: the x86-64 baseline has no SSE4.1 rounding
// instruction, and the surface floors tens of times per pixel.
inline int64_t FloorToInt(double x) {
  const int64_t i = static_cast<int64_t>(x);
  return i - (x < static_cast<double>(i));
}

// One octave of value noise at lattice coordinates (x, y); in [-1, 1]. Exposed for tests.
double ValueNoise(uint32_t seed, double x, double y);

}  // namespace soffit
