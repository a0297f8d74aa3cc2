#include "tools/synth/synth_image_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "io/canvas.h"
#include "tools/synth/srgb.h"
#include "tools/synth/synth_random.h"

namespace soffit {
namespace {

// An approximately standard normal number from 64 hash bits: the sum of four 16-bit
// uniforms (Irwin-Hall), which is Gaussian to within a few per cent and needs no log or cos.
inline double NormalFromBits(uint64_t bits) {
  const double sum = static_cast<double>((bits & 0xffff) + ((bits >> 16) & 0xffff) +
                                         ((bits >> 32) & 0xffff) + (bits >> 48));
  return (sum / 65536.0 - 2.0) * 1.7320508075688772;
}

}  // namespace

SynthImageRenderer::SynthImageRenderer(const SynthLayout& layout, const SynthSurface& surface,
                                       int image)
    : surface_(surface) {
  const SynthImage& im = layout.images()[image];
  const SynthInstant& in = layout.instant_of(image);
  camera_ = layout.cameras()[im.camera];
  uv_from_undistorted_ = layout.canvas().plane_from_canvas() * layout.TrueCanvasFromImage(image);
  gain_ = im.gain;
  white_balance_ = im.white_balance;
  vignetting_ = im.vignetting;
  blur_px_ = in.blur_px;
  noise_scale_ = layout.params().sensor_noise;
  noise_seed_ = im.noise_seed;
  nominal_footprint_m_ = layout.params().gsd_mm / 1000.0;
}

Eigen::Vector2d SynthImageRenderer::UvOfPixel(double x, double y) const {
  return ApplyHomography(uv_from_undistorted_, camera_.UndistortPixel({x, y}));
}

void SynthImageRenderer::MapRow(int y, int x0, int n, Eigen::Vector2d* uv) const {
  const Camera& c = camera_;
  const double yd = (y - c.cy) / c.fy;
  Eigen::Vector2d prev(0, 0), prev2(0, 0);  // undistorted coordinates of the last two pixels
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d xy_d((x0 + i - c.cx) / c.fx, yd);
    Eigen::Vector2d xy;
    if (i < 2) {
      xy = c.Undistort(xy_d);
    } else {
      // Extrapolating the last two pixels lands within about 1e-4 pixel of the answer, and
      // each fixed-point round shrinks the error by |3 k1 r^2| (< 0.25): two rounds suffice.
      xy = 2 * prev - prev2;
      for (int k = 0; k < 2; ++k) xy = xy_d - (c.Distort(xy) - xy);
    }
    prev2 = prev;
    prev = xy;
    const Eigen::Vector3d q =
        uv_from_undistorted_ * Eigen::Vector3d(c.fx * xy.x() + c.cx, c.fy * xy.y() + c.cy, 1.0);
    uv[i] = q.head<2>() / q.z();
  }
}

Status SynthImageRenderer::Render(const std::function<Status(int, const uint8_t*)>& sink) const {
  const int w = camera_.width, h = camera_.height;
  // Blurred frames render a margin each side for the blur kernel to read.
  const int margin = blur_px_ > 0 ? static_cast<int>(std::ceil(0.5 * blur_px_)) + 1 : 0;
  const int n = w + 2 * margin;
  // uv of pixels x = -margin - 1 ... w + margin - 1: one extra on the left for the x footprint.
  std::vector<Eigen::Vector2d> prev_uv(n + 1), uv(n + 1);
  std::vector<double> linear(3 * static_cast<size_t>(n));
  std::vector<double> prefix(margin > 0 ? 3 * static_cast<size_t>(n + 1) : 0);
  std::vector<double> blurred(margin > 0 ? 3 * static_cast<size_t>(w) : 0);
  std::vector<uint8_t> out(3 * static_cast<size_t>(w));
  const double half_diag2 = 0.25 * (double(w) * w + double(h) * h);

  // The surface's slow fields on a grid every kBaseStep pixels, two grid rows at a time,
  // bilinearly interpolated in between (their shortest wavelength spans hundreds of pixels).
  const int grid_cols = n / kBaseStep + 2;
  std::vector<SurfaceBase> base_top(grid_cols), base_bottom(grid_cols);
  const auto grid_row = [&](int j, std::vector<SurfaceBase>* row) {
    for (int g = 0; g < grid_cols; ++g) {
      const Eigen::Vector2d p = UvOfPixel(g * kBaseStep - margin, j * kBaseStep);
      (*row)[g] = surface_.SampleBase(p.x(), p.y(), nominal_footprint_m_);
    }
  };
  int grid_j = 0;
  grid_row(0, &base_top);
  grid_row(1, &base_bottom);

  MapRow(-1, -margin - 1, n + 1, prev_uv.data());
  for (int y = 0; y < h; ++y) {
    MapRow(y, -margin - 1, n + 1, uv.data());
    if (y / kBaseStep != grid_j) {
      grid_j = y / kBaseStep;
      std::swap(base_top, base_bottom);
      grid_row(grid_j + 1, &base_bottom);
    }
    const double ty = static_cast<double>(y - grid_j * kBaseStep) / kBaseStep;
    for (int i = 0; i < n; ++i) {
      const int x = i - margin;
      // The pixel's footprint on the plane: the larger of its steps along x and along y.
      const double fx = (uv[i + 1] - uv[i]).norm();
      const double fy = (uv[i + 1] - prev_uv[i + 1]).norm();
      const Eigen::Vector2d& p = uv[i + 1];
      const int g = i / kBaseStep;
      const double tx = static_cast<double>(i - g * kBaseStep) / kBaseStep;
      const auto lerp = [&](double SurfaceBase::*field) {
        const double top = base_top[g].*field + tx * (base_top[g + 1].*field - base_top[g].*field);
        const double bottom =
            base_bottom[g].*field + tx * (base_bottom[g + 1].*field - base_bottom[g].*field);
        return top + ty * (bottom - top);
      };
      const SurfaceBase base{lerp(&SurfaceBase::tone), lerp(&SurfaceBase::roughness),
                             lerp(&SurfaceBase::patch), lerp(&SurfaceBase::grain)};
      const Eigen::Vector3d albedo =
          surface_.AlbedoWithBase(p.x(), p.y(), kOpticalBlur * std::max(fx, fy), base);
      const double dx = x - camera_.cx, dy = y - camera_.cy;
      const double light = gain_ * (1.0 - vignetting_ * (dx * dx + dy * dy) / half_diag2);
      for (int c = 0; c < 3; ++c) linear[3 * i + c] = albedo[c] * white_balance_[c] * light;
    }
    std::swap(prev_uv, uv);

    const uint64_t row_seed = MixBits(noise_seed_ + static_cast<uint64_t>(y));
    const double* src = linear.data() + 3 * margin;  // pixel 0 of the sharp row
    if (margin > 0) {
      // Motion along the track: each pixel is the mean of the sharp row over
      // [x - L/2, x + L/2], read from the running integral of the piecewise-constant row.
      for (int c = 0; c < 3; ++c) prefix[c] = 0;
      for (int i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c) prefix[3 * (i + 1) + c] = prefix[3 * i + c] + linear[3 * i + c];
      }
      const auto integral = [&](double t, int c) {  // t in row-buffer coordinates
        const double s = std::clamp(t + 0.5, 0.0, static_cast<double>(n));
        const int k = std::min(static_cast<int>(s), n - 1);
        return prefix[3 * k + c] + (s - k) * linear[3 * k + c];
      };
      for (int x = 0; x < w; ++x) {
        const double centre = x + margin;
        for (int c = 0; c < 3; ++c) {
          blurred[3 * x + c] =
              (integral(centre + 0.5 * blur_px_, c) - integral(centre - 0.5 * blur_px_, c)) /
              blur_px_;
        }
      }
      src = blurred.data();
    }
    for (int x = 0; x < w; ++x) {
      const uint64_t bits = MixBits(row_seed ^ MixBits(static_cast<uint64_t>(x)));
      for (int c = 0; c < 3; ++c) {
        const double v = src[3 * x + c];
        const double sigma =
            noise_scale_ * std::sqrt(kReadNoise * kReadNoise + kShotNoise * std::max(v, 0.0));
        const double noise = sigma * NormalFromBits(MixBits(bits + static_cast<uint64_t>(c)));
        out[3 * x + c] = EncodeSrgb8(v + noise);
      }
    }
    SOFFIT_RETURN_IF_ERROR(sink(y, out.data()));
  }
  return Status::Ok();
}

Raster8 RenderSynthImage(const SynthLayout& layout, const SynthSurface& surface, int image) {
  SynthImageRenderer renderer(layout, surface, image);
  Raster8 r(renderer.width(), renderer.height(), 3);
  const Status st = renderer.Render([&](int y, const uint8_t* rgb) {
    std::memcpy(r.row(y), rgb, 3 * static_cast<size_t>(r.width));
    return Status::Ok();
  });
  (void)st;  // the sink above cannot fail
  return r;
}

}  // namespace soffit
