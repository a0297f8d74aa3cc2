#include "engine/render/tile_warper.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/check.h"

namespace soffit {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Kernel weights for taps floor(t) - radius + 1 ... floor(t) + radius at fraction f.
inline void KernelWeights(Interpolation k, double f, double* w) {
  switch (k) {
    case Interpolation::kBilinear:
      w[0] = 1 - f;
      w[1] = f;
      return;
    case Interpolation::kBicubic: {
      // Catmull-Rom (Keys, a = -0.5): interpolating, and exact for quadratics.
      const double f2 = f * f, f3 = f2 * f;
      w[0] = -0.5 * f3 + f2 - 0.5 * f;
      w[1] = 1.5 * f3 - 2.5 * f2 + 1;
      w[2] = -1.5 * f3 + 2 * f2 + 0.5 * f;
      w[3] = 0.5 * f3 - 0.5 * f2;
      return;
    }
    case Interpolation::kLanczos3: {
      double sum = 0;
      for (int i = 0; i < 6; ++i) {
        const double d = f - (i - 2);
        double v = 1;
        if (std::abs(d) > 1e-9) {
          const double a = kPi * d;
          v = 3 * std::sin(a) * std::sin(a / 3) / (a * a);
        }
        w[i] = v;
        sum += v;
      }
      // Normalised so flat regions stay flat (the truncated kernel's sum wobbles with f).
      for (int i = 0; i < 6; ++i) w[i] /= sum;
      return;
    }
  }
}

}  // namespace

const char* InterpolationName(Interpolation k) {
  switch (k) {
    case Interpolation::kBilinear:
      return "bilinear";
    case Interpolation::kBicubic:
      return "bicubic";
    case Interpolation::kLanczos3:
      return "lanczos";
  }
  return "bilinear";
}

bool InterpolationFromName(const std::string& name, Interpolation* k) {
  for (Interpolation c :
       {Interpolation::kBilinear, Interpolation::kBicubic, Interpolation::kLanczos3}) {
    if (name == InterpolationName(c)) {
      *k = c;
      return true;
    }
  }
  return false;
}

int InterpolationRadius(Interpolation k) {
  switch (k) {
    case Interpolation::kBilinear:
      return 1;
    case Interpolation::kBicubic:
      return 2;
    case Interpolation::kLanczos3:
      return 3;
  }
  return 1;
}

Result<std::unique_ptr<TileWarper>> TileWarper::Create(
    const Alignment& alignment, const std::vector<Camera>& cameras,
    const std::vector<std::filesystem::path>& files, const ImageReader* reader,
    const PhotometricModel* photometric, const TileWarperOptions& options) {
  if (files.size() != alignment.images.size()) {
    return Status::Internal("TileWarper: one file per alignment image expected");
  }
  std::unique_ptr<TileWarper> w(new TileWarper());
  w->reader_ = reader;
  w->photometric_ = photometric;
  w->options_ = options;
  w->sources_.resize(alignment.images.size());
  if (photometric != nullptr) {
    if (photometric->cameras.size() != cameras.size()) {
      return Status::Internal("TileWarper: one flat field per camera expected");
    }
    for (size_t c = 0; c < cameras.size(); ++c) {
      w->falloff_.emplace_back(photometric->cameras[c], cameras[c]);
    }
  }
  for (const AlignedImage& im : alignment.images) {
    if (!im.placed) continue;
    if (im.camera < 0 || im.camera >= static_cast<int>(cameras.size())) {
      return Status::Invalid("images[" + std::to_string(im.index) + "].camera: camera " +
                             std::to_string(im.camera) + " is not in the survey");
    }
    const Camera& cam = cameras[static_cast<size_t>(im.camera)];
    Source& s = w->sources_[static_cast<size_t>(im.index)];
    s.placed = true;
    s.camera = im.camera;
    s.mapping = ImageMapping(cam, im.canvas_from_image);
    Result<SourceImage> file =
        SourceImage::Open(*reader, files[static_cast<size_t>(im.index)], cam.width, cam.height);
    if (!file.ok()) return file.status();
    s.file = std::move(file).value();
    s.level_width = s.file.width();
    s.level_height = s.file.height();
    if (photometric != nullptr) {
      const Eigen::Vector3d& g = photometric->gains[static_cast<size_t>(im.index)];
      s.inv_gain =
          Eigen::Vector3f(1.0f / static_cast<float>(g.x()), 1.0f / static_cast<float>(g.y()),
                          1.0f / static_cast<float>(g.z()));
    }
    const Eigen::Matrix3d& h = im.canvas_from_image;
    const auto canvas_of = [&](double x, double y) {
      const Eigen::Vector3d q = h * cam.UndistortPixel({x, y}).homogeneous();
      return Eigen::Vector2d(q.x() / q.z(), q.y() / q.z());
    };
    {
      constexpr int kSamples = 64;
      double bx0 = std::numeric_limits<double>::max(), by0 = bx0;
      double bx1 = std::numeric_limits<double>::lowest(), by1 = bx1;
      for (int i = 0; i <= kSamples; ++i) {
        const double u = static_cast<double>(i) / kSamples;
        for (const Eigen::Vector2d& b : {Eigen::Vector2d(u * (cam.width - 1), 0),
                                         Eigen::Vector2d(u * (cam.width - 1), cam.height - 1),
                                         Eigen::Vector2d(0, u * (cam.height - 1)),
                                         Eigen::Vector2d(cam.width - 1, u * (cam.height - 1))}) {
          const Eigen::Vector2d c = canvas_of(b.x(), b.y());
          if (!std::isfinite(c.x()) || !std::isfinite(c.y())) {
            return Status::Invalid("images[" + std::to_string(im.index) +
                                   "].canvas_from_image: the frame border maps to infinity");
          }
          bx0 = std::min(bx0, c.x());
          bx1 = std::max(bx1, c.x());
          by0 = std::min(by0, c.y());
          by1 = std::max(by1, c.y());
        }
      }
      s.x0 = static_cast<int64_t>(std::floor(bx0)) - 2;
      s.y0 = static_cast<int64_t>(std::floor(by0)) - 2;
      s.x1 = static_cast<int64_t>(std::ceil(bx1)) + 3;
      s.y1 = static_cast<int64_t>(std::ceil(by1)) + 3;
    }
    if (!options.mip_prefilter) continue;
    // The canvas scale at the frame centre, from a pixel step through the forward mapping.
    const double cx = 0.5 * cam.width, cy = 0.5 * cam.height;
    const Eigen::Vector2d c0 = canvas_of(cx, cy);
    const Eigen::Vector2d ex = canvas_of(cx + 1, cy) - c0, ey = canvas_of(cx, cy + 1) - c0;
    const double scale = std::sqrt(std::abs(ex.x() * ey.y() - ex.y() * ey.x()));
    if (!(scale > 0) || !std::isfinite(scale)) continue;
    int level = static_cast<int>(std::floor(std::log2(1.0 / scale) + 1e-9));
    level = std::clamp(level, 0, 30);
    while (level > 0) {
      int64_t lw = 0, lh = 0;
      if (s.file.LevelSize(*reader, level, &lw, &lh).ok()) {
        s.level = level;
        s.level_width = lw;
        s.level_height = lh;
        break;
      }
      --level;
      ++w->prefilter_fallbacks_;
    }
  }
  return w;
}

template <typename RowFn>
void TileWarper::MapRows(const Source& s, const PixelRect& rect, Scratch* scratch,
                         RowFn&& row) const {
  const int64_t i0 = std::clamp<int64_t>(s.x0 - rect.x, 0, rect.width);
  const int64_t i1 = std::clamp<int64_t>(s.x1 - rect.x, 0, rect.width);
  const int64_t j0 = std::clamp<int64_t>(s.y0 - rect.y, 0, rect.height);
  const int64_t j1 = std::clamp<int64_t>(s.y1 - rect.y, 0, rect.height);
  const int64_t row_n = std::max<int64_t>(0, i1 - i0);
  scratch->px.resize(static_cast<size_t>(row_n));
  scratch->py.resize(static_cast<size_t>(row_n));
  scratch->ok.resize(static_cast<size_t>(row_n));
  for (int64_t j = j0; j < j1; ++j) {
    s.mapping.ToImageRow(static_cast<double>(rect.x + i0), static_cast<double>(rect.y + j), row_n,
                         scratch->px.data(), scratch->py.data(), scratch->ok.data());
    row(j, i0, i1);
  }
}

const TileWarper::Source& TileWarper::PlacedSource(int image) const {
  SOFFIT_CHECK(image >= 0 && image < static_cast<int>(sources_.size()) &&
                   sources_[static_cast<size_t>(image)].placed,
               "image " << image << " is not placed");
  return sources_[static_cast<size_t>(image)];
}

void TileWarper::Validity(int image, const PixelRect& rect, Scratch* scratch,
                          WarpedLayer* out) const {
  const Source& s = PlacedSource(image);
  out->image = image;
  out->valid_count = 0;
  out->rgb.clear();
  out->valid.assign(static_cast<size_t>(rect.pixel_count()), 0);
  MapRows(s, rect, scratch, [&](int64_t j, int64_t i0, int64_t i1) {
    uint8_t* valid = out->valid.data() + j * rect.width;
    const uint8_t* ok = scratch->ok.data();
    int64_t count = 0;
    for (int64_t i = i0; i < i1; ++i) {
      valid[i] = ok[i - i0];
      count += ok[i - i0];
    }
    out->valid_count += count;
  });
}

Status TileWarper::Warp(int image, const PixelRect& rect, Scratch* scratch,
                        WarpedLayer* out) const {
  const Source& s = PlacedSource(image);
  const Camera& cam = s.mapping.camera();
  const int64_t n = rect.pixel_count();
  out->image = image;
  out->valid_count = 0;
  out->rgb.assign(static_cast<size_t>(n) * 3, 0.0f);
  out->valid.assign(static_cast<size_t>(n), 0);
  scratch->lx.resize(static_cast<size_t>(n));
  scratch->ly.resize(static_cast<size_t>(n));
  scratch->inv_light.resize(static_cast<size_t>(n));

  // Pass 1: where every pixel samples the source, and the source region that needs.
  const double sx = static_cast<double>(s.level_width) / s.file.width();
  const double sy = static_cast<double>(s.level_height) / s.file.height();
  const InverseFalloffTable* flat =
      photometric_ != nullptr ? &falloff_[static_cast<size_t>(s.camera)] : nullptr;
  double min_x = std::numeric_limits<double>::max(), min_y = min_x;
  double max_x = std::numeric_limits<double>::lowest(), max_y = max_x;
  MapRows(s, rect, scratch, [&](int64_t j, int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const size_t k = static_cast<size_t>(j * rect.width + i);
      const size_t r = static_cast<size_t>(i - i0);
      if (scratch->ok[r] == 0) continue;
      const double px = scratch->px[r], py = scratch->py[r];
      out->valid[k] = 1;
      ++out->valid_count;
      // Level pixel centres by their normalised position, as the levels are made (a level
      // of odd size does not halve exactly).
      const double lx = (px + 0.5) * sx - 0.5, ly = (py + 0.5) * sy - 0.5;
      scratch->lx[k] = static_cast<float>(lx);
      scratch->ly[k] = static_cast<float>(ly);
      scratch->inv_light[k] = flat != nullptr ? flat->At(NormalisedRadius2(cam, px, py)) : 1.0f;
      min_x = std::min(min_x, static_cast<double>(scratch->lx[k]));
      max_x = std::max(max_x, static_cast<double>(scratch->lx[k]));
      min_y = std::min(min_y, static_cast<double>(scratch->ly[k]));
      max_y = std::max(max_y, static_cast<double>(scratch->ly[k]));
    }
  });
  if (out->valid_count == 0) return Status::Ok();

  const int radius = InterpolationRadius(options_.interpolation);
  const int64_t rx0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(min_x)) - radius + 1);
  const int64_t ry0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(min_y)) - radius + 1);
  const int64_t rx1 =
      std::min<int64_t>(s.level_width - 1, static_cast<int64_t>(std::floor(max_x)) + radius);
  const int64_t ry1 =
      std::min<int64_t>(s.level_height - 1, static_cast<int64_t>(std::floor(max_y)) + radius);
  const int64_t rw = rx1 - rx0 + 1, rh = ry1 - ry0 + 1;
  // uint16_t elements, enough for either code size.
  scratch->region.resize(static_cast<size_t>((rw * rh * 3 * s.file.bytes_per_sample() + 1) / 2));
  SOFFIT_RETURN_IF_ERROR(
      s.file.ReadRgb(*reader_, s.level, rx0, ry0, rw, rh, scratch->region.data()));
  if (s.file.eight_bit()) {
    Interpolate(s, n, rx0, ry0, rw, reinterpret_cast<const uint8_t*>(scratch->region.data()),
                *scratch, out);
  } else {
    Interpolate(s, n, rx0, ry0, rw, scratch->region.data(), *scratch, out);
  }
  return Status::Ok();
}

template <typename T>
void TileWarper::Interpolate(const Source& s, int64_t n, int64_t rx0, int64_t ry0, int64_t rw,
                             const T* region, const Scratch& scratch, WarpedLayer* out) const {
  // In linear light, then corrected.
  const float* decode = s.file.decode_table();
  const int64_t lw = s.level_width, lh = s.level_height;
  if (options_.interpolation == Interpolation::kBilinear) {
    // The default, on its own: the general loop's kernel call, six-tap arrays and per-tap
    // clamps were a third of its time (perf, demo survey). The same operations in the same
    // order, so the same values to the bit, and the same clamps (edge replication; on a
    // coarser level a first column's floor can be -1).
    const Eigen::Vector3f& inv_gain = s.inv_gain;
    for (int64_t k = 0; k < n; ++k) {
      if (out->valid[static_cast<size_t>(k)] == 0) continue;
      const double tx = scratch.lx[static_cast<size_t>(k)], ty = scratch.ly[static_cast<size_t>(k)];
      const double fx = std::floor(tx), fy = std::floor(ty);
      const double ax = tx - fx, ay = ty - fy;
      const double wx0 = 1 - ax, wy0 = 1 - ay;
      const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
      const int64_t x0 = std::clamp<int64_t>(ix, 0, lw - 1) - rx0;
      const int64_t x1 = std::clamp<int64_t>(ix + 1, 0, lw - 1) - rx0;
      const int64_t y0 = std::clamp<int64_t>(iy, 0, lh - 1) - ry0;
      const int64_t y1 = std::clamp<int64_t>(iy + 1, 0, lh - 1) - ry0;
      const T* r0 = region + static_cast<size_t>(y0 * rw) * 3;
      const T* r1 = region + static_cast<size_t>(y1 * rw) * 3;
      const T* p00 = r0 + x0 * 3;
      const T* p01 = r0 + x1 * 3;
      const T* p10 = r1 + x0 * 3;
      const T* p11 = r1 + x1 * 3;
      const float light = scratch.inv_light[static_cast<size_t>(k)];
      float* o = &out->rgb[static_cast<size_t>(k) * 3];
      for (int c = 0; c < 3; ++c) {
        const double top = wx0 * decode[p00[c]] + ax * decode[p01[c]];
        const double bottom = wx0 * decode[p10[c]] + ax * decode[p11[c]];
        const double v = wy0 * top + ay * bottom;
        o[c] = std::max(0.0f, static_cast<float>(v)) * light * inv_gain[c];
      }
    }
    return;
  }
  const int radius = InterpolationRadius(options_.interpolation);
  const int taps = 2 * radius;
  double wx[6], wy[6];
  int64_t ix[6], iy[6];
  for (int64_t k = 0; k < n; ++k) {
    if (out->valid[static_cast<size_t>(k)] == 0) continue;
    const double tx = scratch.lx[static_cast<size_t>(k)], ty = scratch.ly[static_cast<size_t>(k)];
    const double fx = std::floor(tx), fy = std::floor(ty);
    KernelWeights(options_.interpolation, tx - fx, wx);
    KernelWeights(options_.interpolation, ty - fy, wy);
    for (int t = 0; t < taps; ++t) {
      // Clamped to the image (edge replication), then made relative to the region, which
      // holds every clamped index by construction.
      ix[t] = std::clamp<int64_t>(static_cast<int64_t>(fx) - radius + 1 + t, 0, lw - 1) - rx0;
      iy[t] = std::clamp<int64_t>(static_cast<int64_t>(fy) - radius + 1 + t, 0, lh - 1) - ry0;
    }
    double acc[3] = {0, 0, 0};
    for (int v = 0; v < taps; ++v) {
      const T* row = region + static_cast<size_t>(iy[v] * rw) * 3;
      double racc[3] = {0, 0, 0};
      for (int u = 0; u < taps; ++u) {
        const T* p = row + ix[u] * 3;
        racc[0] += wx[u] * decode[p[0]];
        racc[1] += wx[u] * decode[p[1]];
        racc[2] += wx[u] * decode[p[2]];
      }
      acc[0] += wy[v] * racc[0];
      acc[1] += wy[v] * racc[1];
      acc[2] += wy[v] * racc[2];
    }
    const float light = scratch.inv_light[static_cast<size_t>(k)];
    float* o = &out->rgb[static_cast<size_t>(k) * 3];
    for (int c = 0; c < 3; ++c) {
      o[c] = std::max(0.0f, static_cast<float>(acc[c])) * light * s.inv_gain[c];
    }
  }
}

}  // namespace soffit
