#include "tools/synth/noise_field.h"

#include <algorithm>
#include <cmath>

#include "tools/synth/synth_random.h"

namespace soffit {
namespace {

inline double LatticeValue(uint32_t seed, int64_t ix, int64_t iy) {
  uint64_t h = static_cast<uint64_t>(ix) * 0x9E3779B185EBCA87ULL ^
               static_cast<uint64_t>(iy) * 0xC2B2AE3D27D4EB4FULL ^ seed;
  h ^= h >> 32;
  h *= 0xd6e8feb86659fd93ULL;
  h ^= h >> 32;
  return static_cast<double>(static_cast<uint32_t>(h)) * (2.0 / 4294967296.0) - 1.0;
}

// Quintic fade: C2-continuous, so the noise has no visible lattice creases.
inline double Fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

inline double ValueNoiseInline(uint32_t seed, double x, double y) {
  const int64_t ix = FloorToInt(x), iy = FloorToInt(y);
  const double tx = Fade(x - static_cast<double>(ix)), ty = Fade(y - static_cast<double>(iy));
  const double v00 = LatticeValue(seed, ix, iy);
  const double v10 = LatticeValue(seed, ix + 1, iy);
  const double v01 = LatticeValue(seed, ix, iy + 1);
  const double v11 = LatticeValue(seed, ix + 1, iy + 1);
  const double top = v00 + (v10 - v00) * tx;
  const double bottom = v01 + (v11 - v01) * tx;
  return top + (bottom - top) * ty;
}

}  // namespace

double ValueNoise(uint32_t seed, double x, double y) { return ValueNoiseInline(seed, x, y); }

NoiseField::NoiseField(uint64_t seed, double longest_m, double shortest_m, double persistence,
                       double stretch) {
  SynthRandom rng(seed);
  double total = 0;
  double amplitude = 1;
  for (double wl = longest_m; wl >= shortest_m * 0.999; wl *= 0.5) {
    Octave o;
    const double angle = rng.Uniform(0, 2 * 3.14159265358979323846);
    // A rotation would turn grain that runs along u, so stretched fields keep their axes and
    // are decorrelated by the offset alone.
    const double theta = stretch == 1.0 ? angle : 0.0;
    const double freq = 1.0 / wl;
    o.a = std::cos(theta) * freq / stretch;
    o.b = -std::sin(theta) * freq;
    o.c = std::sin(theta) * freq / stretch;
    o.d = std::cos(theta) * freq;
    o.ou = rng.Uniform(0, 1000);
    o.ov = rng.Uniform(0, 1000);
    o.wavelength_m = wl;
    o.amplitude = amplitude;
    o.seed = static_cast<uint32_t>(rng.NextBits());
    total += amplitude;
    amplitude *= persistence;
    octaves_.push_back(o);
  }
  for (Octave& o : octaves_) o.amplitude /= total;
}

double NoiseField::Sample(double u, double v, double footprint_m) const {
  double sum = 0;
  const double inv_footprint = 1.0 / footprint_m;
  for (const Octave& o : octaves_) {
    // Full weight at four or more footprints per wavelength, none at two (Nyquist), smooth
    // in between so zooming never pops an octave in or out.
    const double samples_per_wave = o.wavelength_m * inv_footprint;
    if (samples_per_wave <= 2.0) break;  // octaves only get shorter from here
    double w = 1.0;
    if (samples_per_wave < 4.0) {
      const double t = (samples_per_wave - 2.0) * 0.5;
      w = t * t * (3 - 2 * t);
    }
    const double x = o.a * u + o.b * v + o.ou;
    const double y = o.c * u + o.d * v + o.ov;
    sum += w * o.amplitude * ValueNoiseInline(o.seed, x, y);
  }
  return sum;
}

}  // namespace soffit
