// Renders one synthetic camera image: the surface seen through the image's true pose, lens
// distortion, vignetting, exposure and white balance, motion blur (blurred frames only) and
// sensor noise, encoded as 8-bit sRGB.
//
// Each pixel is the surface sampled at the plane point its (distorted) centre sees, with the
// pixel's own footprint on the plane widened by kOpticalBlur for the lens and demosaicing, so
// the image is anti-aliased by construction. The surface's slow fields (SurfaceBase) are
// sampled every kBaseStep pixels and interpolated, which changes the reflectance by well
// under 0.1% and saves most of the noise evaluations. Noise comes from a counter-based hash of
// (image noise seed, pixel): the image is the same whatever thread renders it.
//
// Thread safety: a renderer is used by one thread; any number of renderers (of the same or
// different images) may run at once on one shared layout and surface, which must outlive
// them. Memory: a few rows of the image, never the whole image.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>

#include "io/status.h"
#include "tools/synth/raster.h"
#include "tools/synth/synth_layout.h"
#include "tools/synth/synth_surface.h"

namespace soffit {

class SynthImageRenderer {
 public:
  static constexpr double kOpticalBlur = 1.25;
  // Sensor noise (linear units, sensor_noise = 1): read noise and the shot-noise factor.
  static constexpr double kReadNoise = 0.002;
  static constexpr double kShotNoise = 0.00012;
  // Spacing of the grid on which the surface's slow fields are sampled and interpolated.
  static constexpr int kBaseStep = 16;

  SynthImageRenderer(const SynthLayout& layout, const SynthSurface& surface, int image);

  int width() const { return camera_.width; }
  int height() const { return camera_.height; }

  // Renders the rows top to bottom, handing each to `sink` as 3 * width() bytes of RGB. The
  // buffer is reused for the next row. Stops at, and returns, the first failing sink status.
  Status Render(const std::function<Status(int y, const uint8_t* rgb)>& sink) const;

  // The plane point (u, v) that the centre of (distorted) pixel (x, y) sees.
  Eigen::Vector2d UvOfPixel(double x, double y) const;

 private:
  // Fills uv for pixels x0 .. x0 + n - 1 of row y, warm-starting the undistortion from the
  // previous pixel.
  void MapRow(int y, int x0, int n, Eigen::Vector2d* uv) const;

  const SynthSurface& surface_;
  Camera camera_;
  Eigen::Matrix3d uv_from_undistorted_;
  double gain_;
  Eigen::Vector3d white_balance_;
  double vignetting_;
  double blur_px_;
  double noise_scale_;
  uint64_t noise_seed_;
  double nominal_footprint_m_;
};

// The whole image in memory (for tests and small images; the generator streams instead).
Raster8 RenderSynthImage(const SynthLayout& layout, const SynthSurface& surface, int image);

}  // namespace soffit
