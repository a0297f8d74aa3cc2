#include "engine/align/line_observer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include <Eigen/Eigenvalues>

#include "engine/check.h"

namespace soffit {
namespace {

// Profile step across the line, pixels: fine enough that the parabola through a peak and its
// neighbours is not biased by the sampling of a 1-2 px wide edge.
constexpr double kStep = 0.5;
// Nearest depth (metres) at which a segment running behind the camera is cut.
constexpr double kMinDepth = 1e-3;
constexpr float kInvalid = std::numeric_limits<float>::quiet_NaN();

std::string Bad(const char* field, const std::string& rule, double value) {
  std::ostringstream ss;
  ss << "LineObserverOptions." << field << ": " << rule << ", got " << value;
  return ss.str();
}

struct Sample {
  Eigen::Vector2d pixel;        // predicted position, distorted (recorded) pixels
  Eigen::Vector2d tangent;      // unit, in the recorded image
  Eigen::Vector2d normal;       // unit, tangent turned by +90 degrees
  std::vector<float> gradient;  // at offsets (j - J) kStep, J = half_steps; NaN off the frame
};

struct Prediction {
  int line = 0;
  std::vector<Sample> samples;
  Eigen::Vector2d normal = Eigen::Vector2d::Zero();  // mean of the samples' normals
  std::vector<double> summed;  // per offset: sum of the samples' valid gradients
  std::vector<double> counts;  // per offset: how many samples have a valid gradient there
  double expected = 0;         // half the line's strongest mean gradient (see CommonShift)
};

// Bilinear grey value; the point must be within [0, w-1] x [0, h-1].
double Bilinear(const GrayImageView& image, double x, double y) {
  const int x0 = std::min(static_cast<int>(x), image.width - 2);
  const int y0 = std::min(static_cast<int>(y), image.height - 2);
  const double fx = x - x0, fy = y - y0;
  const uint8_t* r0 = image.row(y0) + x0;
  const uint8_t* r1 = image.row(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// Liang-Barsky: clips the segment a + s (b - a), s in [0, 1], to the box; false when outside.
bool ClipToBox(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, Eigen::Vector2d* a,
               Eigen::Vector2d* b) {
  double s0 = 0, s1 = 1;
  const Eigen::Vector2d d = *b - *a;
  for (int axis = 0; axis < 2; ++axis) {
    const double p[2] = {-d[axis], d[axis]};
    const double q[2] = {(*a)[axis] - lo[axis], hi[axis] - (*a)[axis]};
    for (int k = 0; k < 2; ++k) {
      if (p[k] == 0) {
        if (q[k] < 0) return false;
        continue;
      }
      const double r = q[k] / p[k];
      if (p[k] < 0) {
        s0 = std::max(s0, r);
      } else {
        s1 = std::min(s1, r);
      }
    }
  }
  if (s0 > s1) return false;
  const Eigen::Vector2d start = *a + s0 * d;
  *b = *a + s1 * d;
  *a = start;
  return true;
}

// The undistorted pixel of a point in the camera frame (z > 0): where a distortion-free
// camera would see it, the space in which straight edges stay straight.
Eigen::Vector2d UndistortedProjection(const Camera& camera, const Eigen::Vector3d& p) {
  return {camera.fx * p.x() / p.z() + camera.cx, camera.fy * p.y() / p.z() + camera.cy};
}

// Step 1: the samples of one line where the pose puts it: inside the frame or within the
// search radius of it, since a line the pose puts just outside may well be inside.
std::vector<Sample> PredictSamples(const Camera& camera, const Pose& camera_from_world,
                                   const StructureLine& line, const Eigen::Vector2d& box_lo,
                                   const Eigen::Vector2d& box_hi, int width, int height,
                                   const LineObserverOptions& o) {
  Eigen::Vector3d p0 = camera_from_world.Apply(line.from);
  Eigen::Vector3d p1 = camera_from_world.Apply(line.to);
  if (p0.z() < kMinDepth && p1.z() < kMinDepth) return {};
  if (p0.z() < kMinDepth) p0 = p1 + (p0 - p1) * (p1.z() - kMinDepth) / (p1.z() - p0.z());
  if (p1.z() < kMinDepth) p1 = p0 + (p1 - p0) * (p0.z() - kMinDepth) / (p0.z() - p1.z());
  Eigen::Vector2d a = UndistortedProjection(camera, p0), b = UndistortedProjection(camera, p1);
  if (!ClipToBox(box_lo, box_hi, &a, &b)) return {};
  const double length = (b - a).norm();
  if (length < o.spacing_px) return {};
  const Eigen::Vector2d dir = (b - a) / length;

  std::vector<Sample> samples;
  const double r = o.search_radius_px;
  for (double s = 0; s <= length; s += o.spacing_px) {
    const Eigen::Vector2d q = a + s * dir;
    const Eigen::Vector2d d = camera.DistortPixel(q);
    if (!(d.x() >= -r && d.y() >= -r && d.x() <= width - 1 + r && d.y() <= height - 1 + r)) {
      continue;
    }
    // Far outside the frame the lens model can fold back onto it; the round trip catches it.
    if ((camera.UndistortPixel(d) - q).norm() > 0.01) continue;
    Sample sample;
    sample.pixel = d;
    sample.tangent = (camera.DistortPixel(q + dir) - camera.DistortPixel(q - dir)).normalized();
    sample.normal = Eigen::Vector2d(-sample.tangent.y(), sample.tangent.x());
    samples.push_back(std::move(sample));
  }
  return samples;
}

// Step 2: the gradient along the normal at offsets -R..R (kStep apart) from the sample.
std::vector<float> GradientProfile(const GrayImageView& image, const Sample& s, int half_steps,
                                   const std::vector<double>& kernel,
                                   const LineObserverOptions& o) {
  const int kr = static_cast<int>(kernel.size() / 2);
  const int pad = kr + 1;  // the smoothing's radius plus one for the central difference
  const int n = 2 * (half_steps + pad) + 1;
  const int along = static_cast<int>(std::floor(o.along_half_length_px));
  std::vector<double> grey(n);
  std::vector<bool> valid(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d centre = s.pixel + (i - half_steps - pad) * kStep * s.normal;
    double sum = 0;
    bool inside = true;
    for (int k = -along; k <= along && inside; ++k) {
      const Eigen::Vector2d p = centre + k * s.tangent;
      inside = p.x() >= 0 && p.y() >= 0 && p.x() <= image.width - 1 && p.y() <= image.height - 1;
      if (inside) sum += Bilinear(image, p.x(), p.y());
    }
    valid[i] = inside;
    grey[i] = inside ? sum / (2 * along + 1) : 0;
  }
  std::vector<double> smooth(n, 0);
  std::vector<bool> smooth_valid(n, false);
  for (int i = kr; i < n - kr; ++i) {
    bool ok = true;
    double v = 0;
    for (int k = -kr; k <= kr && ok; ++k) {
      ok = valid[i + k];
      v += kernel[k + kr] * grey[i + k];
    }
    smooth[i] = v;
    smooth_valid[i] = ok;
  }
  std::vector<float> gradient(2 * half_steps + 1, kInvalid);
  for (int j = 0; j < static_cast<int>(gradient.size()); ++j) {
    const int i = j + pad;
    if (smooth_valid[i - 1] && smooth_valid[i + 1]) {
      gradient[j] = static_cast<float>((smooth[i + 1] - smooth[i - 1]) / (2 * kStep));
    }
  }
  return gradient;
}

// A per-offset profile at a fractional offset (pixels), linearly interpolated; 0 outside.
double ProfileAt(const std::vector<double>& profile, double offset_px, int half_steps) {
  const double j = offset_px / kStep + half_steps;
  const int j0 = static_cast<int>(std::floor(j));
  if (j0 < 0 || j0 + 1 >= static_cast<int>(profile.size())) return 0;
  const double f = j - j0;
  return (1 - f) * profile[j0] + f * profile[j0 + 1];
}

// How well an offset explains one line: its samples' summed gradient there, less what the
// line's edge would have given (`expected` per sample) had it been there. So an offset at
// which the line's profile lies in the frame but shows no edge counts against a shift, while
// one that puts the line out of the frame is neutral. Without that, when one edge of a pair
// is just outside the frame and the pose puts it inside, "this line took its partner's edge"
// scores as well as "the partner is where it should be and this line is out of view".
double LineScore(const Prediction& p, double offset_px, int half_steps) {
  return std::abs(ProfileAt(p.summed, offset_px, half_steps)) -
         p.expected * ProfileAt(p.counts, offset_px, half_steps);
}

// Step 3: the image translation (pixels) that best explains all lines at once. Among equal
// scores (parallel lines leave the shift along them free) the smallest shift wins.
Eigen::Vector2d CommonShift(const std::vector<Prediction>& lines, int half_steps, double radius) {
  Eigen::Vector2d best = Eigen::Vector2d::Zero();
  double best_score = -std::numeric_limits<double>::max();
  for (int iy = -half_steps; iy <= half_steps; ++iy) {
    for (int ix = -half_steps; ix <= half_steps; ++ix) {
      const Eigen::Vector2d t(ix * kStep, iy * kStep);
      if (t.norm() > radius) continue;
      double score = 0;
      for (const Prediction& p : lines) score += LineScore(p, t.dot(p.normal), half_steps);
      const double tie = 1e-9 * std::max(1.0, std::abs(best_score));
      if (score > best_score + tie || (score > best_score - tie && t.norm() < best.norm())) {
        best_score = score;
        best = t;
      }
    }
  }
  return best;
}

struct LineFit {
  Eigen::Vector3d line = Eigen::Vector3d::Zero();  // a x + b y + c = 0, a^2 + b^2 = 1
  std::vector<int> inliers;
};

std::vector<int> InliersOf(const Eigen::Vector3d& l, const std::vector<Eigen::Vector2d>& pts,
                           double bound, double* sum_sq) {
  std::vector<int> in;
  *sum_sq = 0;
  for (int i = 0; i < static_cast<int>(pts.size()); ++i) {
    const double r = l.x() * pts[i].x() + l.y() * pts[i].y() + l.z();
    if (std::abs(r) <= bound) {
      in.push_back(i);
      *sum_sq += r * r;
    }
  }
  return in;
}

// Total least squares through the chosen points.
Eigen::Vector3d FitLine(const std::vector<Eigen::Vector2d>& pts, const std::vector<int>& use) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int i : use) mean += pts[i];
  mean /= static_cast<double>(use.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int i : use) cov += (pts[i] - mean) * (pts[i] - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Eigen::Vector2d n = eig.eigenvectors().col(0);  // smallest eigenvalue: the normal
  return {n.x(), n.y(), -n.dot(mean)};
}

// Step 5: RANSAC over pairs (all of them for the usual few dozen samples), then two total
// least-squares refits on the inliers.
LineFit RobustLineFit(const std::vector<Eigen::Vector2d>& pts, double bound) {
  const int n = static_cast<int>(pts.size());
  std::vector<std::pair<int, int>> pairs;
  constexpr int kExhaustiveUpTo = 80;
  if (n <= kExhaustiveUpTo) {
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) pairs.push_back({i, j});
    }
  } else {
    std::mt19937 rng(12345);  // fixed: the same image gives the same observation
    std::uniform_int_distribution<int> pick(0, n - 1);
    for (int k = 0; k < 3000; ++k) pairs.push_back({pick(rng), pick(rng)});
  }
  LineFit fit;
  double best_sum = 0;
  for (const auto& [i, j] : pairs) {
    const Eigen::Vector2d d = pts[j] - pts[i];
    if (d.norm() < 1e-6) continue;
    const Eigen::Vector2d nrm = Eigen::Vector2d(-d.y(), d.x()).normalized();
    const Eigen::Vector3d l(nrm.x(), nrm.y(), -nrm.dot(pts[i]));
    double sum = 0;
    std::vector<int> in = InliersOf(l, pts, bound, &sum);
    if (in.size() > fit.inliers.size() || (in.size() == fit.inliers.size() && sum < best_sum)) {
      fit.line = l;
      fit.inliers = std::move(in);
      best_sum = sum;
    }
  }
  for (int round = 0; round < 2 && fit.inliers.size() >= 2; ++round) {
    fit.line = FitLine(pts, fit.inliers);
    fit.inliers = InliersOf(fit.line, pts, bound, &best_sum);
  }
  return fit;
}

}  // namespace

Status LineObserverOptions::Check() const {
  if (!(spacing_px >= 1 && spacing_px <= 10000)) {
    return Status::Invalid(Bad("spacing_px", "must be in [1, 10000]", spacing_px));
  }
  if (!(search_radius_px >= 2 && search_radius_px <= 500)) {
    return Status::Invalid(Bad("search_radius_px", "must be in [2, 500]", search_radius_px));
  }
  if (!(refine_radius_px >= 1 && refine_radius_px <= search_radius_px)) {
    return Status::Invalid(
        Bad("refine_radius_px", "must be in [1, search_radius_px]", refine_radius_px));
  }
  if (!(along_half_length_px >= 0 && along_half_length_px <= 50)) {
    return Status::Invalid(Bad("along_half_length_px", "must be in [0, 50]", along_half_length_px));
  }
  if (!(smoothing_sigma_px >= 0 && smoothing_sigma_px <= 10)) {
    return Status::Invalid(Bad("smoothing_sigma_px", "must be in [0, 10]", smoothing_sigma_px));
  }
  if (!(min_edge_strength >= 0 && std::isfinite(min_edge_strength))) {
    return Status::Invalid(Bad("min_edge_strength", "must be finite and >= 0", min_edge_strength));
  }
  if (!(border_margin_px >= 1 && border_margin_px <= 1000)) {
    return Status::Invalid(Bad("border_margin_px", "must be in [1, 1000]", border_margin_px));
  }
  if (!(max_residual_px > 0 && max_residual_px <= 100)) {
    return Status::Invalid(Bad("max_residual_px", "must be in (0, 100]", max_residual_px));
  }
  if (min_samples < 2)
    return Status::Invalid(Bad("min_samples", "must be at least 2", min_samples));
  if (!(min_inlier_fraction >= 0 && min_inlier_fraction <= 1)) {
    return Status::Invalid(Bad("min_inlier_fraction", "must be in [0, 1]", min_inlier_fraction));
  }
  return Status::Ok();
}

std::vector<LineObservation> ObserveLines(const GrayImageView& image, const Camera& camera,
                                          const Pose& world_from_camera,
                                          const std::vector<StructureLine>& lines,
                                          const LineObserverOptions& options) {
  const Status s = options.Check();
  if (!s.ok()) throw StatusError(s);
  SOFFIT_CHECK(!image.empty(), "empty image");
  SOFFIT_CHECK(image.width == camera.width && image.height == camera.height,
               "image is " << image.width << "x" << image.height << ", camera " << camera.id
                           << " is " << camera.width << "x" << camera.height);
  const LineObserverOptions& o = options;

  // The frame widened by the search radius, in undistorted pixels: the bounding box of its
  // traced border, where each line is clipped before sampling.
  Eigen::Vector2d box_lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector2d box_hi = -box_lo;
  constexpr int kBorderSamples = 32;
  const double widen = o.search_radius_px;
  const double x0 = -widen, y0 = -widen;
  const double x1 = image.width - 1 + widen, y1 = image.height - 1 + widen;
  for (int k = 0; k <= kBorderSamples; ++k) {
    const double fx = x0 + (x1 - x0) * k / kBorderSamples;
    const double fy = y0 + (y1 - y0) * k / kBorderSamples;
    for (const Eigen::Vector2d& p : {Eigen::Vector2d(fx, y0), Eigen::Vector2d(fx, y1),
                                     Eigen::Vector2d(x0, fy), Eigen::Vector2d(x1, fy)}) {
      const Eigen::Vector2d u = camera.UndistortPixel(p);
      box_lo = box_lo.cwiseMin(u);
      box_hi = box_hi.cwiseMax(u);
    }
  }

  const int half_steps = static_cast<int>(std::lround(o.search_radius_px / kStep));
  std::vector<double> kernel = {1.0};
  if (o.smoothing_sigma_px > 0) {
    const double sigma = o.smoothing_sigma_px / kStep;
    const int r = static_cast<int>(std::ceil(3 * sigma));
    kernel.assign(2 * r + 1, 0);
    double sum = 0;
    for (int k = -r; k <= r; ++k) sum += kernel[k + r] = std::exp(-0.5 * k * k / (sigma * sigma));
    for (double& w : kernel) w /= sum;
  }

  const Pose camera_from_world = world_from_camera.Inverse();
  std::vector<Prediction> predictions;
  for (int l = 0; l < static_cast<int>(lines.size()); ++l) {
    Prediction p;
    p.line = l;
    p.samples = PredictSamples(camera, camera_from_world, lines[l], box_lo, box_hi, image.width,
                               image.height, o);
    if (p.samples.empty()) continue;
    p.summed.assign(2 * half_steps + 1, 0);
    p.counts.assign(2 * half_steps + 1, 0);
    for (Sample& sample : p.samples) {
      sample.gradient = GradientProfile(image, sample, half_steps, kernel, o);
      p.normal += sample.normal;
      for (size_t j = 0; j < p.summed.size(); ++j) {
        if (std::isnan(sample.gradient[j])) continue;
        p.summed[j] += sample.gradient[j];
        p.counts[j] += 1;
      }
    }
    p.normal.normalize();
    // The strongest mean gradient where at least half the samples see the profile (a mean
    // over a few border samples is mostly noise).
    for (size_t j = 0; j < p.summed.size(); ++j) {
      if (p.counts[j] >= 0.5 * p.samples.size()) {
        p.expected = std::max(p.expected, 0.5 * std::abs(p.summed[j]) / p.counts[j]);
      }
    }
    predictions.push_back(std::move(p));
  }
  if (predictions.empty()) return {};

  const Eigen::Vector2d shift = CommonShift(predictions, half_steps, o.search_radius_px);

  std::vector<LineObservation> out;
  const int refine_steps = static_cast<int>(std::lround(o.refine_radius_px / kStep));
  for (const Prediction& p : predictions) {
    const double offset = shift.dot(p.normal);
    const double polarity = ProfileAt(p.summed, offset, half_steps) >= 0 ? 1.0 : -1.0;
    const int centre = static_cast<int>(std::lround(offset / kStep)) + half_steps;
    const double m = o.border_margin_px;
    int in_frame = 0;
    std::vector<Eigen::Vector2d> refined;
    for (const Sample& sample : p.samples) {
      // Only where the shifted line is inside the frame is its edge expected to be seen.
      const Eigen::Vector2d expected = sample.pixel + offset * sample.normal;
      if (!(expected.x() >= m && expected.y() >= m && expected.x() <= image.width - 1 - m &&
            expected.y() <= image.height - 1 - m)) {
        continue;
      }
      ++in_frame;
      const std::vector<float>& g = sample.gradient;
      int best = -1;
      for (int j = std::max(1, centre - refine_steps);
           j <= std::min(static_cast<int>(g.size()) - 2, centre + refine_steps); ++j) {
        if (std::isnan(g[j])) continue;
        if (best < 0 || polarity * g[j] > polarity * g[best]) best = j;
      }
      if (best < 0 || polarity * g[best] < o.min_edge_strength) continue;
      const double gm = polarity * g[best - 1], g0 = polarity * g[best],
                   gp = polarity * g[best + 1];
      // A peak on the window's edge is a slope into some other edge, not this one.
      if (std::isnan(gm) || std::isnan(gp) || gm > g0 || gp > g0) continue;
      const double denominator = gm - 2 * g0 + gp;
      const double delta =
          denominator < 0 ? std::clamp(0.5 * (gm - gp) / denominator, -0.5, 0.5) : 0.0;
      const double along_normal = (best - half_steps + delta) * kStep;
      const Eigen::Vector2d edge = sample.pixel + along_normal * sample.normal;
      if (!(edge.x() >= m && edge.y() >= m && edge.x() <= image.width - 1 - m &&
            edge.y() <= image.height - 1 - m)) {
        continue;
      }
      refined.push_back(camera.UndistortPixel(edge));
    }
    if (static_cast<int>(refined.size()) < o.min_samples) continue;
    const LineFit fit = RobustLineFit(refined, o.max_residual_px);
    const int kept = static_cast<int>(fit.inliers.size());
    if (kept < o.min_samples || kept < o.min_inlier_fraction * in_frame) continue;

    LineObservation obs;
    obs.line = p.line;
    obs.fit = fit.line;
    obs.in_frame = in_frame;
    obs.offset_px = offset;
    double sum_sq = 0;
    for (int i : fit.inliers) {
      obs.samples.push_back(refined[i]);
      const double r = fit.line.x() * refined[i].x() + fit.line.y() * refined[i].y() + fit.line.z();
      sum_sq += r * r;
    }
    obs.rms_px = std::sqrt(sum_sq / kept);
    out.push_back(std::move(obs));
  }
  return out;
}

}  // namespace soffit
