#include "tools/synth/synth_surface.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tools/synth/synth_random.h"

namespace soffit {
namespace {

// Stream tags: each part of the surface draws from its own stream, so changing one knob
// (say the crack density) leaves the rest of the surface exactly as it was.
constexpr uint64_t kTagCracks = 1;
constexpr uint64_t kTagTone = 2;
constexpr uint64_t kTagRoughness = 3;
constexpr uint64_t kTagFine = 4;
constexpr uint64_t kTagPatches = 5;
constexpr uint64_t kTagGrain = 6;
constexpr uint64_t kTagMarkers = 7;
constexpr uint64_t kTagSand = 8;
constexpr uint64_t kTagAggregate = 9;
constexpr uint64_t kTagPores = 10;
constexpr uint64_t kTagBoards = 11;

constexpr double kBevelWidthM = 0.025;
constexpr double kBevelGain = 0.22;  // the chamfer faces the light: brighter
constexpr double kJointWidthM = 0.0015;
constexpr double kJointContrast = 0.07;
const Eigen::Vector3d kPaste(0.36, 0.35, 0.33);
const Eigen::Vector3d kEfflorescence(0.78, 0.78, 0.75);
const Eigen::Vector3d kStainFilter(0.80, 1.00, 1.45);  // stains take more blue: brownish

double Smoothstep(double lo, double hi, double x) {
  const double t = std::clamp((x - lo) / (hi - lo), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Fraction of a pixel of half-side h covered by the band [a, b] across it.
double BandCoverage(double x, double a, double b, double h) {
  return std::max(0.0, std::min(x + h, b) - std::max(x - h, a)) / (2 * h);
}

// Fraction of a pixel of half-side h at distance d from the centre of a disc of radius r.
// A disc smaller than the pixel reaches at most its share of the pixel's area, so a grain
// that shrinks below a pixel fades instead of flickering.
double DiscCoverage(double d, double r, double h) {
  const double peak = std::min(1.0, 0.785398 * r * r / (h * h));
  const double reach = std::max(r, h);
  return peak * std::clamp((reach - d) / (2 * h) + 0.5, 0.0, 1.0);
}

}  // namespace

double SynthSurface::GrainLayer::Sample(double u, double v, double h, double probability) const {
  // Once a cell is no bigger than two pixels the grains are below resolution: the layer
  // fades to its mean (no change) instead of aliasing.
  const double cells_per_pixel = 2 * h * inv_cell;
  if (cells_per_pixel >= 0.5) return 0.0;
  const double fade = 1.0 - Smoothstep(0.25, 0.5, cells_per_pixel);
  const int64_t iu = FloorToInt(u * inv_cell), iv = FloorToInt(v * inv_cell);
  const uint64_t bits = MixBits(seed ^ (static_cast<uint64_t>(iu) * 0x9E3779B97F4A7C15ULL) ^
                                (static_cast<uint64_t>(iv) * 0xC2B2AE3D27D4EB4FULL));
  const double fu = static_cast<double>(iu), fv = static_cast<double>(iv);
  // One hash gives presence and radius (16 bits each), brightness (16) and position (8 + 8:
  // a 256th of a cell is finer than any pixel that can resolve the grain).
  const double p = (bits & 0xffff) * (1.0 / 65536.0);
  if (p >= probability) return 0.0;
  const double r = r_min + (r_max - r_min) * ((bits >> 16) & 0xffff) * (1.0 / 65536.0);
  const double b = b_min + (b_max - b_min) * ((bits >> 32) & 0xffff) * (1.0 / 65536.0);
  const double free_m = cell_m - 2 * r;
  const double cu = fu * cell_m + r + free_m * ((bits >> 48) & 0xff) * (1.0 / 255.0);
  const double cv = fv * cell_m + r + free_m * (bits >> 56) * (1.0 / 255.0);
  const double d = std::sqrt((u - cu) * (u - cu) + (v - cv) * (v - cv));
  if (d > r + h) return 0.0;
  return fade * b * DiscCoverage(d, r, h);
}

SynthSurface::SynthSurface(const SynthParams& params, const Plane& plane)
    : plane_(plane),
      seed_(params.seed),
      board_width_m_(params.board_width_m),
      inv_board_width_(1.0 / params.board_width_m) {
  const uint64_t s = params.seed;
  cracks_ = CrackNetwork::Generate(DeriveSeed(s, kTagCracks), plane.u_min, plane.u_max, plane.v_min,
                                   plane.v_max, params.crack_density, params.min_cracks);
  tone_ = NoiseField(DeriveSeed(s, kTagTone), 1.6, 0.1, 0.6);
  roughness_ = NoiseField(DeriveSeed(s, kTagRoughness), 0.8, 0.4, 0.5);
  fine_ = NoiseField(DeriveSeed(s, kTagFine), 0.016, 0.002, 0.85);
  patches_ = NoiseField(DeriveSeed(s, kTagPatches), 1.2, 0.1, 0.55);
  grain_ = NoiseField(DeriveSeed(s, kTagGrain), 0.1, 0.05, 0.6, 10.0);
  sand_ = {DeriveSeed(s, kTagSand), 0.002, 1 / 0.002, 0.00025, 0.00075, -0.35, 0.35};
  aggregate_ = {DeriveSeed(s, kTagAggregate), 0.008, 1 / 0.008, 0.001, 0.0035, -0.20, 0.20};
  pores_ = {DeriveSeed(s, kTagPores), 0.025, 1 / 0.025, 0.0004, 0.003, -0.80, -0.50};

  // Markers: one per grid cell with probability 0.75, kept clear of the cell's edges.
  marker_spacing_m_ = params.marker_spacing_m;
  inv_marker_spacing_ = 1.0 / marker_spacing_m_;
  const double r = 0.5 * params.marker_diameter_m;
  marker_cols_ =
      std::max(0, static_cast<int>(std::floor((plane.u_max - plane.u_min) / marker_spacing_m_)));
  marker_rows_ =
      std::max(0, static_cast<int>(std::floor((plane.v_max - plane.v_min) / marker_spacing_m_)));
  marker_of_cell_.assign(static_cast<size_t>(marker_cols_) * marker_rows_, -1);
  SynthRandom mrng(DeriveSeed(s, kTagMarkers));
  for (int j = 0; j < marker_rows_; ++j) {
    for (int i = 0; i < marker_cols_; ++i) {
      const bool present = mrng.Chance(0.75);
      const double free_m = 0.5 * marker_spacing_m_ - 1.5 * r;  // keep a margin for blur
      const double ju = mrng.Uniform(-free_m, free_m), jv = mrng.Uniform(-free_m, free_m);
      if (!present) continue;
      SynthMarker m;
      char id[16];
      std::snprintf(id, sizeof id, "M%03d", static_cast<int>(markers_.size()));
      m.id = id;
      m.uv = {plane.u_min + (i + 0.5) * marker_spacing_m_ + ju,
              plane.v_min + (j + 0.5) * marker_spacing_m_ + jv};
      m.diameter_m = params.marker_diameter_m;
      marker_of_cell_[static_cast<size_t>(j) * marker_cols_ + i] =
          static_cast<int>(markers_.size());
      markers_.push_back(m);
    }
  }

  for (int k = 0; k < params.bevels; ++k) {
    const double t = (k + 1.0) / (params.bevels + 1.0);
    bevels_.push_back({plane.v_min + t * (plane.v_max - plane.v_min), kBevelWidthM});
  }
}

double SynthSurface::MarkerCoverage(double u, double v, double h, double* marker_light) const {
  *marker_light = 0;
  if (marker_cols_ == 0 || marker_rows_ == 0) return 0;
  const double fu = (u - plane_.u_min) * inv_marker_spacing_;
  const double fv = (v - plane_.v_min) * inv_marker_spacing_;
  const int i = static_cast<int>(FloorToInt(fu)), j = static_cast<int>(FloorToInt(fv));
  if (i < 0 || j < 0 || i >= marker_cols_ || j >= marker_rows_) return 0;
  const int idx = marker_of_cell_[static_cast<size_t>(j) * marker_cols_ + i];
  if (idx < 0) return 0;
  const SynthMarker& m = markers_[idx];
  const double r = 0.5 * m.diameter_m;
  const double d = std::sqrt((u - m.uv.x()) * (u - m.uv.x()) + (v - m.uv.y()) * (v - m.uv.y()));
  if (d > r + h) return 0;
  const double all = DiscCoverage(d, r, h);
  const double white = DiscCoverage(d, 0.6 * r, h) - DiscCoverage(d, 0.15 * r, h);
  *marker_light = white * kMarkerWhite + (all - white) * kMarkerBlack;
  return all;
}

SurfaceBase SynthSurface::SampleBase(double u, double v, double footprint_m) const {
  const double f = std::max(footprint_m, 1e-7);
  return {tone_.Sample(u, v, f), roughness_.Sample(u, v, f), patches_.Sample(u, v, f),
          grain_.Sample(u, v, f)};
}

Eigen::Vector3d SynthSurface::AlbedoWithBase(double u, double v, double footprint_m,
                                             const SurfaceBase& base) const {
  const double f = std::max(footprint_m, 1e-7);
  const double h = 0.5 * f;
  // Where the paste is smooth there is little texture of any kind: the sparse regions.
  const double rough = Smoothstep(-0.15, 0.2, base.roughness);
  double g = 1.0 + 0.35 * base.tone + (0.15 + 0.35 * rough) * fine_.Sample(u, v, f);

  g *= 1.0 + sand_.Sample(u, v, h, 0.30 + 0.60 * rough);
  g *= 1.0 + aggregate_.Sample(u, v, h, 0.10 + 0.40 * rough);
  g *= 1.0 + pores_.Sample(u, v, h, 0.03 + 0.12 * rough);

  // Formwork: each board a slightly different tone with a faint grain along the span, and a
  // faint joint line between boards.
  const double board_pos = (v - plane_.v_min) * inv_board_width_;
  const double board = static_cast<double>(FloorToInt(board_pos));
  const double board_tone =
      UnitFromBits(
          DeriveSeed(seed_, kTagBoards, static_cast<uint64_t>(static_cast<int64_t>(board)))) -
      0.5;
  g *= 1.0 + 0.03 * board_tone + 0.05 * base.grain;
  const double joint_v =
      plane_.v_min + static_cast<double>(FloorToInt(board_pos + 0.5)) * board_width_m_;
  g *= 1.0 - kJointContrast *
                 BandCoverage(v, joint_v - 0.5 * kJointWidthM, joint_v + 0.5 * kJointWidthM, h);

  for (const SynthBevel& b : bevels_) {
    g *= 1.0 + kBevelGain * BandCoverage(v, b.v_m, b.v_m + b.width_m, h);
  }

  Eigen::Vector3d rgb = kPaste * std::max(0.0, g);
  const double patch = base.patch;
  // Thresholds put stains on about 6% of the soffit and efflorescence on about 3%.
  const double stain = Smoothstep(0.30, 0.52, patch);
  if (stain > 0) {
    rgb = rgb.cwiseProduct(Eigen::Vector3d::Ones() - 0.20 * stain * kStainFilter);
  }
  const double efflorescence = Smoothstep(0.40, 0.60, -patch);
  if (efflorescence > 0) {
    rgb += 0.45 * efflorescence * (kEfflorescence - rgb);
  }

  rgb *= 1.0 - cracks_.Sample(u, v, f).darkening;

  // Markers are printed stickers: they cover whatever is beneath.
  double marker_light = 0;
  const double marker = MarkerCoverage(u, v, h, &marker_light);
  if (marker > 0) rgb = rgb * (1.0 - marker) + Eigen::Vector3d::Constant(marker_light);
  return rgb.cwiseMax(0.0).cwiseMin(1.0);
}

std::vector<StructureLine> SynthSurface::StructureLines() const {
  std::vector<StructureLine> lines;
  for (size_t k = 0; k < bevels_.size(); ++k) {
    for (int edge = 0; edge < 2; ++edge) {
      const double v = bevels_[k].v_m + edge * bevels_[k].width_m;
      StructureLine l;
      l.id = "bevel" + std::to_string(k) + (edge == 0 ? "_a" : "_b");
      l.from = plane_.PointAt(plane_.u_min, v);
      l.to = plane_.PointAt(plane_.u_max, v);
      lines.push_back(l);
    }
  }
  return lines;
}

std::vector<Marker> SynthSurface::SurveyMarkers() const {
  std::vector<Marker> out;
  for (const SynthMarker& m : markers_) {
    out.push_back(Marker{m.id, plane_.PointAt(m.uv.x(), m.uv.y()), m.diameter_m});
  }
  return out;
}

}  // namespace soffit
