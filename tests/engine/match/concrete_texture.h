// Test data for the matcher: a procedural concrete-like texture defined on the continuous
// plane, rendered into image A and, through a known homography, into image B, so the two see
// exactly the same surface with no resampling blur between them.
//
// The texture is multi-octave value noise (quintic-interpolated lattice values) plus speckle
// (small soft dark and light pores), with a low-frequency mask that fades the fine detail to
// almost nothing in some regions, as on real soffits. Deterministic for a given seed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <tbb/parallel_for.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/match/gray_image.h"

namespace soffit::testing {

struct TextureParams {
  uint64_t seed = 7;
  double base = 120;
  double shading_amplitude = 25;  // smooth large-scale shading
  double shading_wavelength = 500;
  // Octaves from coarse to fine: wavelength halves, amplitude scales by `persistence`.
  double detail_wavelength = 64;
  int detail_octaves = 5;
  double detail_amplitude = 30;
  double persistence = 0.65;
  double speckle_density = 0.012;  // pores per pixel^2
  double speckle_contrast = 45;
  double low_texture_fraction = 0.3;  // share of the plane where the detail fades out
  // Fine grain: a sum of plane waves with random directions and phases and wavelengths in
  // [grain_min_wavelength, grain_max_wavelength]. Band-limited, so nothing of it survives at
  // coarse pyramid levels but aliasing, unlike value noise whose spectrum reaches down to
  // low frequencies.
  double grain_amplitude = 0;  // standard deviation, grey levels
  int grain_waves = 32;
  double grain_min_wavelength = 2.8;
  double grain_max_wavelength = 4.5;
};

class ConcreteTexture {
 public:
  explicit ConcreteTexture(TextureParams p) : p_(p) {
    std::mt19937_64 rng(p.seed * 7919 + 13);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (int i = 0; i < (p.grain_amplitude > 0 ? p.grain_waves : 0); ++i) {
      const double angle = 2 * 3.14159265358979323846 * unit(rng);
      const double wavelength =
          p.grain_min_wavelength + (p.grain_max_wavelength - p.grain_min_wavelength) * unit(rng);
      const double k = 2 * 3.14159265358979323846 / wavelength;
      waves_.push_back(
          {k * std::cos(angle), k * std::sin(angle), 2 * 3.14159265358979323846 * unit(rng)});
    }
  }

  double operator()(double x, double y) const {
    double v = p_.base + p_.shading_amplitude *
                             Noise(x / p_.shading_wavelength, y / p_.shading_wavelength, 101);
    // Mask: 1 where the surface is textured, 0.08 in the bland regions. The mask noise has a
    // standard deviation of about 0.35, so 0.7 (f - 0.5) cuts off roughly the fraction f.
    double mask = 1;
    if (p_.low_texture_fraction > 0) {
      const double m = Noise(x / 700.0, y / 700.0, 202);
      const double cut = 0.7 * (p_.low_texture_fraction - 0.5);
      mask = 0.08 + 0.92 * Smooth(std::clamp((m - cut + 0.05) / 0.1, 0.0, 1.0));
    }
    double detail = 0, amplitude = p_.detail_amplitude, wavelength = p_.detail_wavelength;
    for (int o = 0; o < p_.detail_octaves; ++o) {
      detail += amplitude * Noise(x / wavelength, y / wavelength, 300 + o);
      amplitude *= p_.persistence;
      wavelength *= 0.5;
    }
    v += mask * (detail + Speckle(x, y));
    if (!waves_.empty()) {
      double grain = 0;
      for (const Wave& w : waves_) grain += std::cos(w.kx * x + w.ky * y + w.phase);
      v += p_.grain_amplitude * std::sqrt(2.0 / waves_.size()) * grain;
    }
    return v;
  }

 private:
  static double Smooth(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

  uint32_t Hash(int64_t ix, int64_t iy, uint32_t salt) const {
    uint64_t h = static_cast<uint64_t>(ix) * 0x9E3779B97F4A7C15ull ^
                 static_cast<uint64_t>(iy) * 0xC2B2AE3D27D4EB4Full ^
                 (p_.seed + salt) * 0x165667B19E3779F9ull;
    h ^= h >> 31;
    h *= 0xD6E8FEB86659FD93ull;
    h ^= h >> 32;
    return static_cast<uint32_t>(h);
  }
  double Unit(int64_t ix, int64_t iy, uint32_t salt) const {  // [-1, 1)
    return Hash(ix, iy, salt) * (2.0 / 4294967296.0) - 1.0;
  }
  double Noise(double x, double y, uint32_t salt) const {
    const double fx = std::floor(x), fy = std::floor(y);
    const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
    const double tx = Smooth(x - fx), ty = Smooth(y - fy);
    const double a = Unit(ix, iy, salt), b = Unit(ix + 1, iy, salt);
    const double c = Unit(ix, iy + 1, salt), d = Unit(ix + 1, iy + 1, salt);
    return (a + tx * (b - a)) + ty * ((c + tx * (d - c)) - (a + tx * (b - a)));
  }
  // One pore at most per 6x6 cell, at a random place, radius 0.8..2.5 px.
  double Speckle(double x, double y) const {
    if (p_.speckle_density <= 0) return 0;
    constexpr double kCell = 6.0;
    const double probability = std::min(1.0, p_.speckle_density * kCell * kCell);
    const int64_t cx = static_cast<int64_t>(std::floor(x / kCell));
    const int64_t cy = static_cast<int64_t>(std::floor(y / kCell));
    double v = 0;
    for (int64_t j = cy - 1; j <= cy + 1; ++j) {
      for (int64_t i = cx - 1; i <= cx + 1; ++i) {
        const uint32_t h = Hash(i, j, 555);
        if ((h & 0xffff) / 65536.0 >= probability) continue;
        const double px = (i + ((h >> 16) & 0xff) / 256.0) * kCell;
        const double py = (j + (h >> 24) / 256.0) * kCell;
        const double r = 0.8 + 1.7 * ((Hash(i, j, 556) & 0xffff) / 65536.0);
        const double d2 = (x - px) * (x - px) + (y - py) * (y - py);
        if (d2 > 9 * r * r) continue;
        const double sign = (Hash(i, j, 557) & 1) ? 1.0 : -0.6;
        v += sign * p_.speckle_contrast * std::exp(-d2 / (2 * r * r));
      }
    }
    return v;
  }

  struct Wave {
    double kx, ky, phase;
  };
  TextureParams p_;
  std::vector<Wave> waves_;
};

struct Photometric {
  double gain = 1;
  double offset = 0;
  double noise_sigma = 0;  // Gaussian, grey levels
  uint64_t noise_seed = 1;
  // Sub-samples per axis averaged into a pixel: a sensor integrates over its pixel, and
  // point sampling would alias the finest texture differently in A and B.
  int supersample = 2;
};

// Renders image pixel (x, y) as the mean of texture(surface_from_image * q) over the pixel's
// square, with the photometric change, rounded and clamped to 8 bits.
inline GrayImage RenderImage(const ConcreteTexture& texture, int width, int height,
                             const Eigen::Matrix3d& surface_from_image, const Photometric& ph) {
  GrayImage image(width, height);
  const int n = std::max(1, ph.supersample);
  // Rows in parallel, each with its own noise stream, so the image does not depend on the
  // thread count.
  tbb::parallel_for(0, height, [&](int y) {
    std::mt19937_64 rng(ph.noise_seed * 1000003ull + static_cast<uint64_t>(y));
    std::normal_distribution<double> noise(0.0, 1.0);
    uint8_t* row = image.mutable_row(y);
    for (int x = 0; x < width; ++x) {
      double sum = 0;
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
          const Eigen::Vector3d q(x - 0.5 + (i + 0.5) / n, y - 0.5 + (j + 0.5) / n, 1.0);
          const Eigen::Vector2d s = (surface_from_image * q).hnormalized();
          sum += texture(s.x(), s.y());
        }
      }
      double v = ph.gain * sum / (n * n) + ph.offset;
      if (ph.noise_sigma > 0) v += ph.noise_sigma * noise(rng);
      row[x] = static_cast<uint8_t>(std::clamp(std::lround(v), 0l, 255l));
    }
  });
  return image;
}

// A homography from its parts: B's pixel p maps to A as  R(angle) * s * p + t, plus a small
// perspective row.
inline Eigen::Matrix3d MakeAFromB(double angle_deg, double scale, double tx, double ty,
                                  double px = 0, double py = 0) {
  const double a = angle_deg * 3.14159265358979323846 / 180.0;
  Eigen::Matrix3d h;
  h << scale * std::cos(a), -scale * std::sin(a), tx,  //
      scale * std::sin(a), scale * std::cos(a), ty,    //
      px, py, 1;
  return h;
}

// RMS distance between where two homographies send B's pixels, over the B pixels (on a grid
// of `step`) that land inside A (a_width x a_height) under `truth`.
inline double RmsOverOverlap(const Eigen::Matrix3d& estimate, const Eigen::Matrix3d& truth,
                             int b_width, int b_height, int a_width, int a_height, int step = 8,
                             int* samples = nullptr) {
  double sum = 0;
  int n = 0;
  for (int y = 0; y < b_height; y += step) {
    for (int x = 0; x < b_width; x += step) {
      const Eigen::Vector2d t = (truth * Eigen::Vector3d(x, y, 1)).hnormalized();
      if (t.x() < 0 || t.y() < 0 || t.x() > a_width - 1 || t.y() > a_height - 1) continue;
      const Eigen::Vector2d e = (estimate * Eigen::Vector3d(x, y, 1)).hnormalized();
      sum += (e - t).squaredNorm();
      ++n;
    }
  }
  if (samples != nullptr) *samples = n;
  return n > 0 ? std::sqrt(sum / n) : 1e9;
}

}  // namespace soffit::testing
