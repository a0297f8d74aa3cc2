#include "engine/crack/crack_polylines.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <unordered_map>

#include "io/atomic_file.h"

namespace soffit {
namespace {

uint64_t PixelKey(int64_t x, int64_t y) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(y)) << 32) | static_cast<uint32_t>(x);
}

struct UnionFind {
  std::vector<int64_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int64_t Find(int64_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  }
  void Union(int64_t a, int64_t b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

void DouglasPeucker(const std::vector<Eigen::Vector2d>& p, size_t a, size_t b, double eps,
                    std::vector<uint8_t>* keep) {
  if (b <= a + 1) return;
  const Eigen::Vector2d d = p[b] - p[a];
  const double len = d.norm();
  double worst = -1;
  size_t at = a;
  for (size_t i = a + 1; i < b; ++i) {
    const Eigen::Vector2d e = p[i] - p[a];
    const double dist = len > 1e-12 ? std::abs(d.x() * e.y() - d.y() * e.x()) / len : e.norm();
    if (dist > worst) {
      worst = dist;
      at = i;
    }
  }
  if (worst > eps) {
    (*keep)[at] = 1;
    DouglasPeucker(p, a, at, eps, keep);
    DouglasPeucker(p, at, b, eps, keep);
  }
}

double Length(const std::vector<Eigen::Vector2d>& p) {
  double s = 0;
  for (size_t i = 1; i < p.size(); ++i) s += (p[i] - p[i - 1]).norm();
  return s;
}

}  // namespace

void CrackPolylineCollector::Add(std::vector<SkeletonPiece> pieces) {
  std::lock_guard lock(mutex_);
  for (SkeletonPiece& p : pieces) pieces_.push_back(std::move(p));
}

CrackPolylineSet CrackPolylineCollector::Finish(double simplify_px, double min_length_px) {
  std::lock_guard lock(mutex_);
  // Pieces sorted by their first pixel, so the result does not depend on which tile's Add()
  // came first.
  std::sort(pieces_.begin(), pieces_.end(), [](const SkeletonPiece& a, const SkeletonPiece& b) {
    return std::make_pair(a.pixels.front()[1], a.pixels.front()[0]) <
               std::make_pair(b.pixels.front()[1], b.pixels.front()[0]) ||
           (a.pixels.front() == b.pixels.front() && a.pixels.back() < b.pixels.back());
  });
  const size_t n = pieces_.size();
  // End pixels -> (piece, end) with end 0 = front, 1 = back.
  std::unordered_map<uint64_t, std::vector<std::pair<int64_t, int>>> ends;
  for (size_t i = 0; i < n; ++i) {
    const auto& f = pieces_[i].pixels.front();
    const auto& b = pieces_[i].pixels.back();
    ends[PixelKey(f[0], f[1])].push_back({static_cast<int64_t>(i), 0});
    ends[PixelKey(b[0], b[1])].push_back({static_cast<int64_t>(i), 1});
  }
  // Cracks: pieces whose pixels touch (8-adjacent or shared). The skeleton is the same
  // whatever the tiling, so this grouping is too, however the pieces were cut.
  UnionFind cracks(n);
  {
    std::unordered_map<uint64_t, int64_t> owner;
    for (size_t i = 0; i < n; ++i) {
      for (const auto& q : pieces_[i].pixels)
        owner.emplace(PixelKey(q[0], q[1]), static_cast<int64_t>(i));
    }
    for (size_t i = 0; i < n; ++i) {
      for (const auto& q : pieces_[i].pixels) {
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            auto it = owner.find(PixelKey(q[0] + dx, q[1] + dy));
            if (it != owner.end()) cracks.Union(static_cast<int64_t>(i), it->second);
          }
        }
      }
    }
  }
  // Open ends across tile borders: 8-adjacent open ends of other pieces.
  std::vector<std::array<int64_t, 2>> link(2 * n, {-1, -1});  // (piece, end) per (piece, end)
  for (size_t i = 0; i < n; ++i) {
    for (int e = 0; e < 2; ++e) {
      const SkeletonPiece& p = pieces_[i];
      if (!(e == 0 ? p.open_front : p.open_back)) continue;
      const auto& px = e == 0 ? p.pixels.front() : p.pixels.back();
      std::vector<std::pair<int64_t, int>> candidates;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0) continue;
          auto it = ends.find(PixelKey(px[0] + dx, px[1] + dy));
          if (it == ends.end()) continue;
          for (const auto& [j, f] : it->second) {
            const SkeletonPiece& q = pieces_[j];
            if (static_cast<size_t>(j) == i || !(f == 0 ? q.open_front : q.open_back)) continue;
            candidates.push_back({j, f});
          }
        }
      }
      if (candidates.size() == 1) link[2 * i + e] = {candidates[0].first, candidates[0].second};
    }
  }
  // Keep only mutual, unique links.
  for (size_t k = 0; k < 2 * n; ++k) {
    const auto l = link[k];
    if (l[0] < 0) continue;
    const auto back = link[2 * l[0] + l[1]];
    if (back[0] != static_cast<int64_t>(k / 2) || back[1] != static_cast<int64_t>(k % 2)) {
      link[k] = {-1, -1};
    }
  }
  // Walk chains of linked pieces into polylines.
  std::vector<uint8_t> used(n, 0);
  CrackPolylineSet out;
  std::unordered_map<int64_t, int64_t> crack_number;
  auto emit = [&](std::vector<std::pair<int64_t, bool>> chain) {
    CrackPolyline pl;
    double width_sum = 0;
    std::vector<Eigen::Vector2d> pts;
    for (const auto& [piece, reversed] : chain) {
      const SkeletonPiece& p = pieces_[piece];
      width_sum += p.width_sum;
      pl.pixels += static_cast<int64_t>(p.pixels.size());
      for (size_t k = 0; k < p.pixels.size(); ++k) {
        const auto& q = p.pixels[reversed ? p.pixels.size() - 1 - k : k];
        pts.emplace_back(static_cast<double>(q[0]), static_cast<double>(q[1]));
      }
    }
    if (pts.size() == 1) pts.push_back(pts[0]);
    std::vector<uint8_t> keep(pts.size(), 0);
    keep.front() = keep.back() = 1;
    DouglasPeucker(pts, 0, pts.size() - 1, simplify_px, &keep);
    for (size_t k = 0; k < pts.size(); ++k) {
      if (keep[k]) pl.points.push_back(pts[k]);
    }
    pl.length_px = Length(pl.points);
    if (pl.length_px < min_length_px) return;
    pl.mean_width_px = pl.pixels > 0 ? width_sum / pl.pixels : 0;
    const int64_t root = cracks.Find(chain.front().first);
    auto it = crack_number.find(root);
    if (it == crack_number.end()) it = crack_number.emplace(root, crack_number.size()).first;
    pl.crack = it->second;
    pl.id = static_cast<int64_t>(out.polylines.size());
    out.polylines.push_back(std::move(pl));
  };
  auto walk = [&](int64_t start, int start_end) {
    // Start at `start`'s end `start_end` (which has no link) and follow links from the other end.
    std::vector<std::pair<int64_t, bool>> chain;
    int64_t piece = start;
    int entry = start_end;
    while (piece >= 0 && !used[piece]) {
      used[piece] = 1;
      chain.push_back({piece, entry == 1});
      const int exit = 1 - entry;
      const auto l = link[2 * piece + exit];
      piece = l[0];
      entry = static_cast<int>(l[1]);
    }
    emit(std::move(chain));
  };
  for (size_t i = 0; i < n; ++i) {
    if (used[i]) continue;
    if (link[2 * i][0] < 0)
      walk(static_cast<int64_t>(i), 0);
    else if (link[2 * i + 1][0] < 0)
      walk(static_cast<int64_t>(i), 1);
  }
  for (size_t i = 0; i < n; ++i) {  // chains closed into rings across tiles
    if (!used[i]) walk(static_cast<int64_t>(i), 0);
  }
  out.crack_count = static_cast<int64_t>(crack_number.size());
  pieces_.clear();
  return out;
}

Status WriteCrackGeoJson(const std::filesystem::path& path, const CrackPolylineSet& set,
                         const SurfaceFrame& frame, GeoJsonCoordinates coordinates) {
  const bool metres = coordinates == GeoJsonCoordinates::kSurfaceMetres;
  nlohmann::json features = nlohmann::json::array();
  for (const CrackPolyline& pl : set.polylines) {
    nlohmann::json coords = nlohmann::json::array();
    for (const Eigen::Vector2d& p : pl.points) {
      if (metres) {
        const Eigen::Vector2d uv = frame.UvFromCanvas(p);
        coords.push_back({std::round(uv.x() * 1e6) / 1e6, std::round(uv.y() * 1e6) / 1e6});
      } else {
        coords.push_back({p.x(), p.y()});
      }
    }
    features.push_back(
        {{"type", "Feature"},
         {"geometry", {{"type", "LineString"}, {"coordinates", coords}}},
         {"properties",
          {{"id", pl.id},
           {"crack", pl.crack},
           {"length_mm", std::round(pl.length_px * frame.mm_per_pixel * 100) / 100},
           {"mean_width_mm", std::round(pl.mean_width_px * frame.mm_per_pixel * 100) / 100}}}});
  }
  nlohmann::json doc = {{"type", "FeatureCollection"},
                        {"soffit",
                         {{"coordinates", metres ? "surface_m" : "canvas_px"},
                          {"description", metres ? "(u, v) on the surface plane, metres"
                                                 : "(x, y) canvas pixel centres, y down"},
                          {"mm_per_pixel", frame.mm_per_pixel},
                          {"origin_m", {frame.origin_u_m, frame.origin_v_m}},
                          {"cracks", set.crack_count}}},
                        {"features", features}};
  return WriteFileAtomically(path, doc.dump() + "\n");
}

}  // namespace soffit
