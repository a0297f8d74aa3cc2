#include "tools/synth/crack_network.h"

#include <algorithm>
#include <cmath>

#include "io/pose.h"
#include "tools/synth/noise_field.h"
#include "tools/synth/synth_random.h"

namespace soffit {
namespace {

constexpr double kCellM = 0.01;
// Segments are filed under every cell within this distance, so a pixel whose footprint is up
// to twice this wide finds all its cracks in its own cell.
constexpr double kIndexReachM = 0.0025;
constexpr double kStepM = 0.003;  // random-walk step: the scale of the crack's jaggedness
constexpr uint64_t kTagNetwork = 0x6372616b;  // "crak"
constexpr int kMaxDepth = 2;

uint64_t CellKey(int64_t cx, int64_t cy) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(cx)) << 32) | static_cast<uint32_t>(cy);
}

// A jagged path: the heading turns by a little noise each step and is pulled back towards a
// slowly wandering target heading, so cracks are tortuous at the aggregate scale but keep a
// general direction over decimetres.
std::vector<Eigen::Vector2d> Walk(SynthRandom& rng, Eigen::Vector2d p, double heading,
                                  double length_m) {
  std::vector<Eigen::Vector2d> pts{p};
  double theta = heading, target = heading;
  const int steps = std::max(2, static_cast<int>(length_m / kStepM));
  for (int k = 0; k < steps; ++k) {
    target += rng.Normal(0, 0.015);
    theta += 0.08 * (target - theta) + rng.Normal(0, 0.20);
    p += kStepM * Eigen::Vector2d(std::cos(theta), std::sin(theta));
    pts.push_back(p);
  }
  return pts;
}

struct Generator {
  SynthRandom rng;
  int network;
  std::vector<SynthCrackPolyline>* out;

  // Fills widths and contrasts along `pts`: a taper (both ends for a main crack, towards the
  // tip for a branch) times a slowly varying factor, so width changes along the crack.
  int Add(std::vector<Eigen::Vector2d> pts, int parent, double width0, double contrast0,
          bool two_ended) {
    SynthCrackPolyline line;
    line.network = network;
    line.parent = parent;
    const size_t n = pts.size();
    double log_mod = 0, contrast_walk = 0;
    for (size_t i = 0; i < n; ++i) {
      const double t = n > 1 ? static_cast<double>(i) / (n - 1) : 0.0;
      const double taper = two_ended ? std::pow(std::sin(kPi * t), 0.4) : std::pow(1.0 - t, 0.6);
      log_mod = 0.97 * log_mod + rng.Normal(0, 0.05);
      contrast_walk = 0.98 * contrast_walk + rng.Normal(0, 0.02);
      line.width_m.push_back(std::clamp(width0 * taper * std::exp(log_mod),
                                        CrackNetwork::kMinWidthM, CrackNetwork::kMaxWidthM));
      line.contrast.push_back(std::clamp(contrast0 + contrast_walk, 0.25, 0.95));
    }
    line.uv = std::move(pts);
    out->push_back(std::move(line));
    return static_cast<int>(out->size()) - 1;
  }

  void Branches(int index, double length_m, int depth) {
    if (depth >= kMaxDepth) return;
    const double spacing_m = depth == 0 ? 0.3 : 0.5;  // mean distance between branches
    const size_t n = (*out)[index].uv.size();
    for (size_t i = n / 10; i + n / 10 < n && i + 1 < n; ++i) {
      if (!rng.Chance(kStepM / spacing_m)) continue;
      const SynthCrackPolyline& parent = (*out)[index];
      const Eigen::Vector2d dir = parent.uv[i + 1] - parent.uv[i];
      const double side = rng.Chance(0.5) ? 1.0 : -1.0;
      const double heading = std::atan2(dir.y(), dir.x()) + side * DegToRad(rng.Uniform(25, 70));
      const double child_len = length_m * rng.Uniform(0.15, 0.5);
      const double width0 = parent.width_m[i] * rng.Uniform(0.4, 0.75);
      const double contrast0 = parent.contrast[i] * 0.9;
      const Eigen::Vector2d start = parent.uv[i];
      const int child = Add(Walk(rng, start, heading, child_len), index, width0, contrast0, false);
      Branches(child, child_len, depth + 1);
    }
  }
};

}  // namespace

CrackNetwork CrackNetwork::Generate(uint64_t seed, double u_min, double u_max, double v_min,
                                    double v_max, double density_per_m2, int min_count) {
  CrackNetwork net;
  const double area = std::max(0.0, (u_max - u_min) * (v_max - v_min));
  const int count = std::max(min_count, static_cast<int>(std::llround(density_per_m2 * area)));
  for (int k = 0; k < count; ++k) {
    // One stream per network: asking for more cracks keeps the first ones where they were.
    Generator gen{SynthRandom(DeriveSeed(seed, kTagNetwork, k)), k, &net.polylines_};
    const Eigen::Vector2d centre(gen.rng.Uniform(u_min, u_max), gen.rng.Uniform(v_min, v_max));
    // Mostly transverse (across the span, along v); the rest in any direction.
    const double heading =
        gen.rng.Chance(0.65) ? kPi / 2 + gen.rng.Normal(0, 0.25) : gen.rng.Uniform(0, kPi);
    const double length = gen.rng.LogUniform(0.15, 1.5);
    const double width0 = gen.rng.LogUniform(0.15e-3, kMaxWidthM);
    const double contrast0 = gen.rng.Uniform(0.45, 0.85);
    // Walk both ways from the seed so the crack is centred on it (and on the plane).
    std::vector<Eigen::Vector2d> back = Walk(gen.rng, centre, heading + kPi, length / 2);
    std::vector<Eigen::Vector2d> fwd = Walk(gen.rng, centre, heading, length / 2);
    std::reverse(back.begin(), back.end());
    back.insert(back.end(), fwd.begin() + 1, fwd.end());
    const int main = gen.Add(std::move(back), -1, width0, contrast0, true);
    gen.Branches(main, length, 0);
  }
  net.network_count_ = count;
  net.BuildIndex();
  return net;
}

int64_t CrackNetwork::vertex_count() const {
  int64_t n = 0;
  for (const auto& p : polylines_) n += static_cast<int64_t>(p.uv.size());
  return n;
}

void CrackNetwork::BuildIndex() {
  std::vector<std::pair<uint64_t, uint32_t>> entries;
  int64_t x0 = INT64_MAX, y0 = INT64_MAX, x1 = INT64_MIN, y1 = INT64_MIN;
  for (const SynthCrackPolyline& line : polylines_) {
    for (size_t i = 0; i + 1 < line.uv.size(); ++i) {
      const Eigen::Vector2d a = line.uv[i], b = line.uv[i + 1];
      Segment s;
      s.ax = a.x();
      s.ay = a.y();
      s.dx = b.x() - a.x();
      s.dy = b.y() - a.y();
      const double len2 = s.dx * s.dx + s.dy * s.dy;
      s.inv_len2 = len2 > 0 ? 1.0 / len2 : 0.0;
      s.wa = line.width_m[i];
      s.wb = line.width_m[i + 1];
      s.ca = line.contrast[i];
      s.cb = line.contrast[i + 1];
      const uint32_t id = static_cast<uint32_t>(segments_.size());
      segments_.push_back(s);
      const double reach = 0.5 * std::max(s.wa, s.wb) + kIndexReachM;
      const int64_t cx0 =
          static_cast<int64_t>(std::floor((std::min(a.x(), b.x()) - reach) / kCellM));
      const int64_t cx1 =
          static_cast<int64_t>(std::floor((std::max(a.x(), b.x()) + reach) / kCellM));
      const int64_t cy0 =
          static_cast<int64_t>(std::floor((std::min(a.y(), b.y()) - reach) / kCellM));
      const int64_t cy1 =
          static_cast<int64_t>(std::floor((std::max(a.y(), b.y()) + reach) / kCellM));
      for (int64_t cy = cy0; cy <= cy1; ++cy) {
        for (int64_t cx = cx0; cx <= cx1; ++cx) entries.emplace_back(CellKey(cx, cy), id);
      }
      x0 = std::min(x0, cx0);
      y0 = std::min(y0, cy0);
      x1 = std::max(x1, cx1);
      y1 = std::max(y1, cy1);
    }
  }
  std::sort(entries.begin(), entries.end());
  cell_segments_.reserve(entries.size());
  for (size_t i = 0; i < entries.size();) {
    size_t j = i;
    while (j < entries.size() && entries[j].first == entries[i].first) {
      cell_segments_.push_back(entries[j].second);
      ++j;
    }
    cells_[entries[i].first] = {static_cast<uint32_t>(cell_segments_.size() - (j - i)),
                                static_cast<uint32_t>(cell_segments_.size())};
    i = j;
  }
  if (segments_.empty()) return;
  bits_x0_ = x0;
  bits_y0_ = y0;
  bits_w_ = x1 - x0 + 1;
  bits_h_ = y1 - y0 + 1;
  occupied_bits_.assign(static_cast<size_t>((bits_w_ * bits_h_ + 63) / 64), 0);
  for (const auto& [key, range] : cells_) {
    const int64_t cx = static_cast<int32_t>(key >> 32);
    const int64_t cy = static_cast<int32_t>(key & 0xffffffffu);
    const int64_t bit = (cy - bits_y0_) * bits_w_ + (cx - bits_x0_);
    occupied_bits_[bit >> 6] |= uint64_t{1} << (bit & 63);
  }
}

bool CrackNetwork::CellMaybeOccupied(int64_t cx, int64_t cy) const {
  if (cx < bits_x0_ || cy < bits_y0_ || cx >= bits_x0_ + bits_w_ || cy >= bits_y0_ + bits_h_) {
    return false;
  }
  const int64_t bit = (cy - bits_y0_) * bits_w_ + (cx - bits_x0_);
  return (occupied_bits_[bit >> 6] >> (bit & 63)) & 1;
}

void CrackNetwork::SampleCell(int64_t cx, int64_t cy, double u, double v, double half_footprint,
                              CrackSample* best) const {
  if (!CellMaybeOccupied(cx, cy)) return;
  const auto it = cells_.find(CellKey(cx, cy));
  if (it == cells_.end()) return;
  for (uint32_t k = it->second.first; k < it->second.second; ++k) {
    const Segment& s = segments_[cell_segments_[k]];
    const double px = u - s.ax, py = v - s.ay;
    const double t = std::clamp((px * s.dx + py * s.dy) * s.inv_len2, 0.0, 1.0);
    const double ex = px - t * s.dx, ey = py - t * s.dy;
    const double d = std::sqrt(ex * ex + ey * ey);
    const double half_w = 0.5 * (s.wa + t * (s.wb - s.wa));
    // The pixel spans [d - h, d + h] across the crack, the crack [-w/2, w/2].
    const double overlap =
        std::min(d + half_footprint, half_w) - std::max(d - half_footprint, -half_w);
    if (overlap <= 0) continue;
    const double coverage = std::min(1.0, overlap / (2 * half_footprint));
    const double contrast = s.ca + t * (s.cb - s.ca);
    best->coverage = std::max(best->coverage, coverage);
    best->darkening = std::max(best->darkening, coverage * contrast);
  }
}

CrackSample CrackNetwork::Sample(double u, double v, double footprint_m) const {
  CrackSample best;
  if (segments_.empty()) return best;
  const double half = 0.5 * std::max(footprint_m, 1e-9);
  const double extra = std::max(0.0, half - kIndexReachM);
  const int64_t cx0 = FloorToInt((u - extra) / kCellM);
  const int64_t cx1 = FloorToInt((u + extra) / kCellM);
  const int64_t cy0 = FloorToInt((v - extra) / kCellM);
  const int64_t cy1 = FloorToInt((v + extra) / kCellM);
  // The same segment may be met in several cells; max() makes that harmless.
  for (int64_t cy = cy0; cy <= cy1; ++cy) {
    for (int64_t cx = cx0; cx <= cx1; ++cx) SampleCell(cx, cy, u, v, half, &best);
  }
  return best;
}

}  // namespace soffit
