#include "tools/evaluate/registration_error.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "io/canvas.h"

namespace soffit {
namespace {

std::string Quote(const std::string& s) { return "\"" + s + "\""; }

// Linear interpolation between order statistics of a sorted vector, p in [0, 1].
double Percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  const double pos = p * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

bool SamePath(const std::string& a, const std::string& b) {
  return std::filesystem::path(a).lexically_normal() == std::filesystem::path(b).lexically_normal();
}

// Least-squares slope of y against x; false when x takes fewer than two values.
bool Slope(const std::vector<double>& x, const std::vector<double>& y, double* slope) {
  const double n = static_cast<double>(x.size());
  if (x.size() < 2) return false;
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= n;
  my /= n;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  if (sxx <= 0) return false;
  *slope = sxy / sxx;
  return true;
}

}  // namespace

Status RegistrationOptions::Check() const {
  if (grid < 2) return Status::Invalid("--grid: must be at least 2, got " + std::to_string(grid));
  return Status::Ok();
}

const char* GaugeKindName(GaugeKind kind) {
  return kind == GaugeKind::kSimilarity ? "similarity" : "rigid";
}

GaugeFit FitGauge(const std::vector<Eigen::Vector2d>& from, const std::vector<Eigen::Vector2d>& to,
                  GaugeKind kind) {
  GaugeFit g;
  g.kind = kind;
  const size_t n = std::min(from.size(), to.size());
  if (n == 0) return g;
  Eigen::Vector2d cf = Eigen::Vector2d::Zero(), ct = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < n; ++i) {
    cf += from[i];
    ct += to[i];
  }
  cf /= static_cast<double>(n);
  ct /= static_cast<double>(n);
  // Umeyama in 2D: with centred a = from - cf, b = to - ct, the rotation maximising
  // sum b . R a has angle atan2(sum a x b, sum a . b); the best scale is then
  // |(sum a . b, sum a x b)| / sum |a|^2.
  double dot = 0, cross = 0, norm2 = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d a = from[i] - cf, b = to[i] - ct;
    dot += a.dot(b);
    cross += a.x() * b.y() - a.y() * b.x();
    norm2 += a.squaredNorm();
  }
  const double theta = std::atan2(cross, dot);
  g.rotation_deg = RadToDeg(theta);
  if (kind == GaugeKind::kSimilarity && norm2 > 0) g.scale = std::hypot(dot, cross) / norm2;
  Eigen::Matrix2d r;
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  g.translation_m = ct - g.scale * (r * cf);
  return g;
}

Eigen::Vector2d ApplyGauge(const GaugeFit& gauge, const Eigen::Vector2d& p) {
  const double theta = DegToRad(gauge.rotation_deg);
  Eigen::Matrix2d r;
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return gauge.scale * (r * p) + gauge.translation_m;
}

ErrorStats ComputeErrorStats(std::vector<double> errors_m, double gsd_m) {
  ErrorStats s;
  s.points = static_cast<int64_t>(errors_m.size());
  if (errors_m.empty()) return s;
  std::sort(errors_m.begin(), errors_m.end());
  double sum2 = 0;
  for (double e : errors_m) sum2 += e * e;
  const double rms = std::sqrt(sum2 / static_cast<double>(errors_m.size()));
  const double median = Percentile(errors_m, 0.5);
  const double p95 = Percentile(errors_m, 0.95);
  const double max = errors_m.back();
  s.rms_px = rms / gsd_m;
  s.median_px = median / gsd_m;
  s.p95_px = p95 / gsd_m;
  s.max_px = max / gsd_m;
  s.rms_mm = rms * 1000.0;
  s.median_mm = median * 1000.0;
  s.p95_mm = p95 * 1000.0;
  s.max_mm = max * 1000.0;
  return s;
}

Result<RegistrationReport> EvaluateRegistration(const Alignment& alignment, const SynthTruth& truth,
                                                const RegistrationOptions& options) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  const size_t n_images = alignment.images.size();
  if (n_images != truth.images.size()) {
    return Status::Invalid("images: " + std::to_string(n_images) + " images, but the truth has " +
                           std::to_string(truth.images.size()) +
                           " (an alignment lists every survey image, placed or not)");
  }
  const std::vector<Camera>& cameras = truth.scene.layout.cameras();
  const CanvasGeometry& truth_canvas = truth.canvas;
  const CanvasGeometry& solution_canvas = alignment.canvas;

  RegistrationReport report;
  report.posed = alignment.posed;
  report.absolute_meaningful = alignment.posed;
  report.grid = options.grid;
  report.truth_gsd_m = truth_canvas.gsd_m;
  report.images = static_cast<int>(n_images);

  // Samples of all placed images, with the range of each image's samples.
  std::vector<Eigen::Vector2d> solution_uv, truth_uv;
  std::vector<std::pair<size_t, size_t>> ranges(n_images, {0, 0});
  const int g = options.grid;
  for (size_t i = 0; i < n_images; ++i) {
    const AlignedImage& im = alignment.images[i];
    const SynthImageTruth& t = truth.images[i];
    const std::string field = "images[" + std::to_string(i) + "]";
    if (im.index != static_cast<int>(i)) {
      return Status::Invalid(field + ".index: expected " + std::to_string(i) + ", got " +
                             std::to_string(im.index));
    }
    if (!SamePath(im.path, t.path)) {
      return Status::Invalid(field + ".path: " + Quote(im.path) + ", but image " +
                             std::to_string(i) + " of the truth is " + Quote(t.path) +
                             " (an alignment of another survey?)");
    }
    if (t.camera < 0 || t.camera >= static_cast<int>(cameras.size())) {
      return Status::Internal("truth image " + std::to_string(i) + " has no camera");
    }
    const Camera& camera = cameras[t.camera];
    ImageError e;
    e.index = static_cast<int>(i);
    e.path = t.path;
    e.strip = t.strip;
    e.order = t.order;
    e.camera = t.camera;
    e.camera_id = camera.id;
    e.placed = im.placed;
    e.reason = im.reason;
    report.per_image.push_back(e);
    if (!im.placed) {
      ++report.unplaced;
      continue;
    }
    ++report.placed;
    // A pose-less alignment's canvas_from_image maps pixels undistorted by the lens it
    // estimated (by none, if it estimated none), not by the truth's.
    const AlignedLens* lens = LensOf(alignment, im.camera);
    const Camera lens_camera = lens != nullptr ? WithLens(camera, *lens) : camera;
    ranges[i].first = solution_uv.size();
    for (int gy = 0; gy < g; ++gy) {
      for (int gx = 0; gx < g; ++gx) {
        const Eigen::Vector2d recorded(gx * (camera.width - 1.0) / (g - 1),
                                       gy * (camera.height - 1.0) / (g - 1));
        const Eigen::Vector2d undistorted = camera.UndistortPixel(recorded);
        Eigen::Vector2d s = solution_canvas.UvFromCanvas(ApplyHomography(
            im.canvas_from_image, lens != nullptr ? lens_camera.UndistortPixel(recorded)
                                                  : undistorted));
        if (alignment.posed) {
          s = truth_canvas.plane.UvOf(solution_canvas.plane.PointAt(s.x(), s.y()));
        }
        const Eigen::Vector2d tr =
            truth_canvas.UvFromCanvas(ApplyHomography(t.canvas_from_image, undistorted));
        if (!s.allFinite()) {
          return Status::Invalid(field + ".canvas_from_image: sends part of the image to infinity");
        }
        solution_uv.push_back(s);
        truth_uv.push_back(tr);
      }
    }
    ranges[i].second = solution_uv.size();
  }
  if (report.placed == 0) return Status::Invalid("images: no placed image to evaluate");

  report.gauge =
      FitGauge(solution_uv, truth_uv, alignment.posed ? GaugeKind::kRigid : GaugeKind::kSimilarity);
  const size_t n = solution_uv.size();
  std::vector<double> absolute_m(n), registration_m(n);
  for (size_t k = 0; k < n; ++k) {
    absolute_m[k] = (solution_uv[k] - truth_uv[k]).norm();
    registration_m[k] = (ApplyGauge(report.gauge, solution_uv[k]) - truth_uv[k]).norm();
  }
  const double gsd = truth_canvas.gsd_m;
  for (ImageError& e : report.per_image) {
    if (!e.placed) continue;
    const auto [begin, end] = ranges[e.index];
    double sum = 0, sum_abs = 0, max = 0;
    for (size_t k = begin; k < end; ++k) {
      sum += registration_m[k];
      sum_abs += absolute_m[k];
      max = std::max(max, registration_m[k]);
    }
    const double count = static_cast<double>(end - begin);
    e.mean_px = sum / count / gsd;
    e.absolute_mean_px = sum_abs / count / gsd;
    e.max_px = max / gsd;
  }
  report.absolute = ComputeErrorStats(std::move(absolute_m), gsd);
  report.registration = ComputeErrorStats(std::move(registration_m), gsd);

  std::map<int, std::pair<std::vector<double>, std::vector<double>>> by_strip;
  std::map<int, int> strip_images;
  for (const ImageError& e : report.per_image) {
    strip_images[e.strip];  // every strip appears, even one with no placed image
    if (!e.placed) continue;
    ++strip_images[e.strip];
    by_strip[e.strip].first.push_back(e.order);
    by_strip[e.strip].second.push_back(e.mean_px);
  }
  for (const auto& [strip, count] : strip_images) {
    StripDrift d;
    d.strip = strip;
    d.images = count;
    double slope = 0;
    const auto it = by_strip.find(strip);
    if (it != by_strip.end() && Slope(it->second.first, it->second.second, &slope)) {
      d.defined = true;
      d.slope_px_per_100_frames = 100.0 * slope;
      if (report.max_drift_strip < 0 || std::abs(d.slope_px_per_100_frames) >
                                            std::abs(report.max_drift_slope_px_per_100_frames)) {
        report.max_drift_slope_px_per_100_frames = d.slope_px_per_100_frames;
        report.max_drift_strip = strip;
      }
    }
    report.strips.push_back(d);
  }
  return report;
}

}  // namespace soffit
