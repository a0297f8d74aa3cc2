// Photometric correction: a flat field (vignetting) per camera and an exposure gain per image
// and channel, so that overlapping images agree in brightness and strips don't step.
//
// Model. A recorded sample of image i at recorded pixel p, in linear light, is
//     I_i(p) = g_i,c * V_cam(i)(r(p)) * L(p)
// with L the light the surface sends (what the canvas should show), g_i,c the image's gain per
// channel (exposure times white balance) and V the lens's radial fall-off,
//     V(r) = exp(b1 r^2 + b2 r^4 + b3 r^6),   r = |p - (cx, cy)| / (half the frame diagonal),
// so V(0) = 1 and log V is linear in b. Correcting is dividing by g_i,c V(r).
//
// Estimation, once per survey, at low resolution. Every placed image is reduced to a
// thumbnail of about `thumbnail_cells` cells on its long side (box means of F x F pixels,
// in linear light), which smooths away texture and any sub-pixel misregistration. For every
// pair of overlapping footprints (engine/render/footprint_index.h), points on a canvas grid of
// about one thumbnail cell in their overlap are looked up in both thumbnails; each point gives
//     log I_a - log I_b = (G_a,c - G_b,c) + (b_a . f(r_a) - b_b . f(r_b))      (G = log g)
// per channel, f(r) = (r^2, r^4, r^6): the surface cancels, which is why the flat field comes
// from overlap ratios rather than from the mean of many frames (a mean needs many frames of
// statistically uniform texture to average the scene away; a survey of a few dozen frames
// per camera, or one where stains and joints recur at the same place in every frame, does
// not have that, whereas a ratio needs only overlap, which a mosaic has by construction).
// The problem is linear in (G, b); it is solved by Ceres with a Huber loss (moving shadows,
// wet patches and misregistered edges are outliers), one 3-channel residual per point, cost
// functors in engine/render/photometric_costs.h. Gauge: each image's log gain carries a weak
// prior towards 0; since the data only see gain differences, the optimum then has exactly
// zero mean log gain per channel (per connected set of images): the gains' geometric mean is
// 1, so the canvas keeps the survey's average exposure. b has a weak prior towards 0 too, so a
// camera without overlaps keeps a flat field of 1.
//
// Thread safety: EstimatePhotometric runs its thumbnails and overlap points on the calling
// thread's TBB arena and the solve on one thread, so the result is the same bits whatever the
// thread count; it may be called from several threads at once. A PhotometricModel is a plain
// value, safe to share read-only. Memory: the thumbnails of all placed images (about 3 x 4 x
// cells^2 x 3/4 bytes each: 37 KiB at 64 cells) and, per overlap point, its observation and
// its residual in the Ceres problem: about kPhotometricBytesPerPoint, measured on the large
// preset (8,957 pairs, 2.18 M points: 2.1 GB); all freed before EstimatePhotometric returns.
// A memory budget therefore caps the points (PhotometricOptions::max_points).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/align/alignment.h"
#include "engine/render/footprint_index.h"
#include "io/camera.h"
#include "io/image_reader.h"
#include "io/progress.h"
#include "io/status.h"

namespace soffit {

// The flat field of one camera: coefficients of log V in r^2, r^4, r^6.
struct VignettingModel {
  std::array<double, 3> log_coeffs{};

  // V at a squared normalised radius.
  double Attenuation(double r2) const {
    return std::exp(r2 * (log_coeffs[0] + r2 * (log_coeffs[1] + r2 * log_coeffs[2])));
  }
};

// Squared normalised radius of recorded pixel (x, y) of `camera` (r = 1 at the frame's
// corners for a centred principal point).
inline double NormalisedRadius2(const Camera& camera, double x, double y) {
  const double dx = x - camera.cx, dy = y - camera.cy;
  return (dx * dx + dy * dy) /
         (0.25 * (double(camera.width) * camera.width + double(camera.height) * camera.height));
}

// 1 / V over one camera's frame, tabulated in r^2 from the centre to the farthest corner and
// interpolated linearly between the nodes, for the warper's inner loop: there the exp of every
// warped pixel took about a tenth of the render (perf, demo survey). With 4096 nodes the
// table is within about 1e-7 of 1 / V for the smooth fall-offs the model fits, far below an
// 8-bit or 16-bit code. Read-only after construction, so any number of threads may share it.
class InverseFalloffTable {
 public:
  InverseFalloffTable() = default;
  InverseFalloffTable(const VignettingModel& model, const Camera& camera);

  float At(double r2) const {
    const double t = r2 * scale_;
    if (!(t < static_cast<double>(kNodes))) return values_[kNodes];  // past the corners
    const int i = static_cast<int>(t);
    const float f = static_cast<float>(t - i);
    return values_[i] + f * (values_[i + 1] - values_[i]);
  }

 private:
  static constexpr int kNodes = 4096;
  double scale_ = 0;            // nodes per unit of r^2
  std::vector<float> values_;   // kNodes + 1
};

struct PhotometricModel {
  std::vector<VignettingModel> cameras;  // one per survey camera
  std::vector<Eigen::Vector3d> gains;    // one per alignment image; (1, 1, 1) when unknown

  // No correction: flat fields of 1, gains of 1.
  static PhotometricModel Identity(int cameras, int images);
};

constexpr int64_t kPhotometricBytesPerPoint = 1024;

struct PhotometricOptions {
  int thumbnail_cells = 64;         // thumbnail cells on an image's long side (>= 8)
  int max_points_per_pair = 400;    // overlap points per pair (>= 8)
  // All pairs together (0: no cap): when pairs x max_points_per_pair would pass it, every pair
  // gets at most max(8, max_points / pairs). For a memory budget (see Memory above).
  int64_t max_points = 0;
  double min_linear = 0.01;         // points darker than this in any channel are dropped (noise)
  double max_linear = 0.90;         // and brighter (clipping)
  bool estimate_vignetting = true;  // false: flat fields stay 1
  bool estimate_gains = true;       // false: gains stay 1
  double gain_prior_sigma = 1.0;    // log units; weak: it only fixes the gauge
  double vignetting_prior_sigma = 1.0;
  double loss_scale = 0.05;  // Huber scale on log ratios (5%)
  int max_iterations = 50;
  Status Check() const;
};

struct PhotometricSummary {
  int images = 0;                // placed images
  int images_unconstrained = 0;  // placed images without a single overlap point
  int pairs = 0;                 // overlapping pairs that gave points
  int64_t points = 0;            // overlap points used
  double rms_before = 0;         // RMS log ratio with no correction
  double rms_after = 0;          // RMS log ratio after correction
  int iterations = 0;
  double seconds = 0;
  int64_t thumbnail_bytes = 0;
  double points_per_pair = 0;  // the most a pair could get: max_points_per_pair, or fewer
};

struct PhotometricInputs {
  const Alignment* alignment = nullptr;
  const std::vector<Camera>* cameras = nullptr;
  const std::vector<std::filesystem::path>* files = nullptr;  // one per alignment image
  const FootprintIndex* footprints = nullptr;
  const ImageReader* reader = nullptr;
  Progress* progress = nullptr;  // optional: advanced once per image reduced to a thumbnail
};

// Estimates the model from the overlaps (see the file comment). Errors: an unreadable image
// (naming the file), an image whose size is not its camera's, bad options.
Result<PhotometricModel> EstimatePhotometric(const PhotometricInputs& inputs,
                                             const PhotometricOptions& options,
                                             PhotometricSummary* summary = nullptr);

// What the model depends on, as a short hex string: the images (paths, cameras, placements,
// homographies), the cameras, the image files' sizes and modification times, and the
// options. A stored model is reused only when this matches.
std::string PhotometricFingerprint(const PhotometricInputs& inputs,
                                   const PhotometricOptions& options);

}  // namespace soffit
