#include "engine/crack/block_features.h"

#include <algorithm>
#include <cmath>

#include "engine/check.h"

namespace soffit {
namespace {

// Bilinear value of `plane` at block-local (lx, ly) of the block whose origin is (x0, y0).
// The interpolation weights come from the local coordinates alone, so they do not depend on
// where the block sits in the region.
float Sample(const FloatPlane& plane, int x0, int y0, float lx, float ly) {
  const float fx = std::floor(lx), fy = std::floor(ly);
  const float ax = lx - fx, ay = ly - fy;
  const int ix = x0 + static_cast<int>(fx), iy = y0 + static_cast<int>(fy);
  const int xa = std::clamp(ix, 0, plane.width - 1), xb = std::clamp(ix + 1, 0, plane.width - 1);
  const int ya = std::clamp(iy, 0, plane.height - 1), yb = std::clamp(iy + 1, 0, plane.height - 1);
  const float top = plane.at(xa, ya) + ax * (plane.at(xb, ya) - plane.at(xa, ya));
  const float bottom = plane.at(xa, yb) + ax * (plane.at(xb, yb) - plane.at(xa, yb));
  return top + ay * (bottom - top);
}

// The part of the line inside [0, bw-1] x [0, bh-1] (Liang-Barsky). False when it misses.
bool ClipToBlock(const RansacLine& line, int bw, int bh, CrackSegment* seg) {
  double t0 = -1e9, t1 = 1e9;
  const double lo[2] = {0, 0}, hi[2] = {static_cast<double>(bw - 1), static_cast<double>(bh - 1)};
  const double p[2] = {line.px, line.py}, d[2] = {line.dx, line.dy};
  for (int a = 0; a < 2; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (p[a] < lo[a] - 1e-9 || p[a] > hi[a] + 1e-9) return false;
      continue;
    }
    double ta = (lo[a] - p[a]) / d[a], tb = (hi[a] - p[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return false;
  seg->x0 = static_cast<float>(p[0] + t0 * d[0]);
  seg->y0 = static_cast<float>(p[1] + t0 * d[1]);
  seg->x1 = static_cast<float>(p[0] + t1 * d[0]);
  seg->y1 = static_cast<float>(p[1] + t1 * d[1]);
  return true;
}

// Sample positions along a segment, at most one pixel apart, both ends included.
int SampleCount(const CrackSegment& s) {
  return std::max(2, static_cast<int>(std::ceil(s.length())) + 1);
}

void SamplePoint(const CrackSegment& s, int i, int n, float* x, float* y) {
  const float t = static_cast<float>(i) / static_cast<float>(n - 1);
  *x = s.x0 + t * (s.x1 - s.x0);
  *y = s.y0 + t * (s.y1 - s.y0);
}

// The pixels of the block at or below its `percentile` of `plane`, in block coordinates.
std::vector<Point2f> DarkestPixels(const FloatPlane& plane, int x0, int y0, int bw, int bh,
                                   double percentile, std::vector<float>* scratch) {
  std::vector<float>& v = *scratch;
  v.clear();
  for (int y = 0; y < bh; ++y) {
    const float* r = plane.row(y0 + y) + x0;
    v.insert(v.end(), r, r + bw);
  }
  const int n = static_cast<int>(v.size());
  const int k = std::clamp(static_cast<int>(std::ceil(percentile * n)), 2, n);
  std::nth_element(v.begin(), v.begin() + (k - 1), v.end());
  const float threshold = v[k - 1];
  std::vector<Point2f> pts;
  pts.reserve(k + 8);
  for (int y = 0; y < bh; ++y) {
    const float* r = plane.row(y0 + y) + x0;
    for (int x = 0; x < bw; ++x) {
      if (r[x] <= threshold) pts.push_back({static_cast<float>(x), static_cast<float>(y)});
    }
  }
  return pts;
}

bool FitChord(const FloatPlane& plane, int x0, int y0, int bw, int bh, const CrackFeatureOptions& o,
              uint64_t seed, std::vector<float>* scratch, CrackSegment* seg) {
  const std::vector<Point2f> pts = DarkestPixels(plane, x0, y0, bw, bh, o.percentile, scratch);
  const RansacLine line = FitLineRansac(pts, o.ransac, seed);
  return line.valid && ClipToBlock(line, bw, bh, seg);
}

// Full width at half depth of the dark line across `seg` at sample (sx, sy), in pixels.
float ProfileWidth(const FloatPlane& intensity, int x0, int y0, float sx, float sy, float nx,
                   float ny, float background, float reach) {
  constexpr float kStep = 0.5f;
  const int half = static_cast<int>(reach / kStep);
  float centre = 1e30f, t_centre = 0;
  for (int i = -3; i <= 3; ++i) {
    const float t = i * kStep;
    const float v = Sample(intensity, x0, y0, sx + t * nx, sy + t * ny);
    if (v < centre) {
      centre = v;
      t_centre = t;
    }
  }
  if (background - centre < 2.f) return 1.f;
  const float level = 0.5f * (background + centre);
  float edge[2];
  for (int side = 0; side < 2; ++side) {
    const float dir = side == 0 ? 1.f : -1.f;
    float prev_t = t_centre, prev_v = centre;
    edge[side] = t_centre + dir * reach;
    for (int i = 1; i <= half; ++i) {
      const float t = t_centre + dir * i * kStep;
      const float v = Sample(intensity, x0, y0, sx + t * nx, sy + t * ny);
      if (v >= level) {
        const float a = (level - prev_v) / std::max(v - prev_v, 1e-6f);
        edge[side] = prev_t + a * (t - prev_t);
        break;
      }
      prev_t = t;
      prev_v = v;
    }
  }
  return std::abs(edge[0] - edge[1]);
}

void MeanStd(const std::vector<float>& v, float* mean, float* std_dev) {
  double s = 0, ss = 0;
  for (float x : v) s += x;
  const double m = s / v.size();
  for (float x : v) ss += (x - m) * (x - m);
  *mean = static_cast<float>(m);
  *std_dev = static_cast<float>(std::sqrt(ss / v.size()));
}

}  // namespace

const char* CrackFeatureName(int feature) {
  static constexpr const char* kNames[kCrackFeatureCount] = {
      "mu_i", "sigma_i", "mu_g", "sigma_g", "r_i", "L_max", "L_min", "mu_L1", "mu_L2", "mu_L3"};
  return feature >= 0 && feature < kCrackFeatureCount ? kNames[feature] : "?";
}

const char* FeatureSetName(FeatureSet set) {
  return set == FeatureSet::kAll10 ? "all10" : "strum9";
}

Result<FeatureSet> ParseFeatureSet(const std::string& name) {
  if (name == "strum9") return FeatureSet::kStrum9;
  if (name == "all10") return FeatureSet::kAll10;
  return Status::Invalid("feature set: '" + name + "' is not strum9 or all10");
}

std::vector<int> FeatureIndices(FeatureSet set) {
  std::vector<int> out;
  for (int f = 0; f < kCrackFeatureCount; ++f) {
    if (set == FeatureSet::kStrum9 && f == kIntensityStd) continue;
    out.push_back(f);
  }
  return out;
}

float CrackSegment::length() const { return std::hypot(x1 - x0, y1 - y0); }

Status CrackFeatureOptions::Check() const {
  if (block_size < 4 || block_size > 256) {
    return Status::Invalid("block size: " + std::to_string(block_size) + " px is outside [4, 256]");
  }
  if (!(percentile > 0 && percentile < 1)) {
    return Status::Invalid("percentile: must lie in (0, 1)");
  }
  if (!(ransac.inlier_distance > 0) || ransac.max_iterations < 1) {
    return Status::Invalid("RANSAC: inlier distance and iterations must be positive");
  }
  if (!(max_width_px >= 1) || max_width_px > kCrackHalo - 8) {
    return Status::Invalid("max crack width: must lie in [1, " + std::to_string(kCrackHalo - 8) +
                           "] px");
  }
  return Status::Ok();
}

uint64_t BlockSeed(int64_t bx, int64_t by) {
  uint64_t z = (static_cast<uint64_t>(bx) << 32) ^ static_cast<uint64_t>(by & 0xffffffff);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

BlockFeatures ComputeBlockFeatures(const CrackPlanes& planes, int x0, int y0, int bw, int bh,
                                   const CrackFeatureOptions& o, uint64_t seed) {
  BlockFeatures out;
  SOFFIT_CHECK(
      bw >= 2 && bh >= 2 && x0 >= 0 && y0 >= 0 && x0 + bw <= planes.width() &&
          y0 + bh <= planes.height(),
      "block " << bw << "x" << bh << " at (" << x0 << ", " << y0 << ") outside the planes");
  std::vector<float> scratch;
  scratch.reserve(static_cast<size_t>(bw) * bh);
  if (!FitChord(planes.pyramid, x0, y0, bw, bh, o, seed, &scratch, &out.pyramid_line)) return out;
  if (!FitChord(planes.intensity, x0, y0, bw, bh, o, seed ^ 0x5bd1e995u, &scratch,
                &out.intensity_line)) {
    return out;
  }

  // Block statistics: mean and median intensity.
  scratch.clear();
  double sum = 0;
  for (int y = 0; y < bh; ++y) {
    const float* r = planes.intensity.row(y0 + y) + x0;
    for (int x = 0; x < bw; ++x) sum += r[x];
    scratch.insert(scratch.end(), r, r + bw);
  }
  const float block_mean = static_cast<float>(sum / (bw * bh));
  const size_t mid = scratch.size() / 2;
  std::nth_element(scratch.begin(), scratch.begin() + mid, scratch.end());
  const float block_median = scratch[mid];

  // Intensity features along the intensity line.
  {
    const CrackSegment& s = out.intensity_line;
    const int n = SampleCount(s);
    std::vector<float> iv(n), gv(n);
    for (int i = 0; i < n; ++i) {
      float x, y;
      SamplePoint(s, i, n, &x, &y);
      iv[i] = Sample(planes.intensity, x0, y0, x, y);
      gv[i] = Sample(planes.gradient, x0, y0, x, y);
    }
    MeanStd(iv, &out.values[kMeanIntensity], &out.values[kIntensityStd]);
    MeanStd(gv, &out.values[kMeanGradient], &out.values[kGradientStd]);
    out.values[kIntensityRatio] =
        block_mean > 1e-3f ? out.values[kMeanIntensity] / block_mean : 1.f;
  }

  // Scale-space features and the width along the pyramid line.
  {
    const CrackSegment& s = out.pyramid_line;
    const int n = SampleCount(s);
    float lmax = -1e30f, lmin = 1e30f;
    double level_sum[3] = {0, 0, 0};
    const float len = s.length();
    const float nx = len > 1e-6f ? -(s.y1 - s.y0) / len : 0.f;
    const float ny = len > 1e-6f ? (s.x1 - s.x0) / len : 1.f;
    std::vector<float> widths(n);
    for (int i = 0; i < n; ++i) {
      float x, y;
      SamplePoint(s, i, n, &x, &y);
      for (int k = 0; k < 3; ++k) {
        const float v = Sample(planes.level[k], x0, y0, x, y);
        lmax = std::max(lmax, v);
        lmin = std::min(lmin, v);
        level_sum[k] += v;
      }
      widths[i] = ProfileWidth(planes.intensity, x0, y0, x, y, nx, ny, block_median,
                               static_cast<float>(o.max_width_px));
    }
    out.values[kPyramidMax] = lmax;
    out.values[kPyramidMin] = lmin;
    for (int k = 0; k < 3; ++k) out.values[kLevel1Mean + k] = static_cast<float>(level_sum[k] / n);
    std::nth_element(widths.begin(), widths.begin() + n / 2, widths.end());
    out.width_px = std::clamp(widths[n / 2], 1.f, static_cast<float>(o.max_width_px));
  }
  out.valid = true;
  return out;
}

}  // namespace soffit
