#include "engine/crack/crack_region_stats.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "io/atomic_file.h"

namespace soffit {
namespace {

double Div(double a, double b) { return b > 0 ? a / b : 0.0; }

}  // namespace

double CrackRegion::crack_block_fraction() const {
  return Div(static_cast<double>(crack_blocks), static_cast<double>(valid_blocks));
}
double CrackRegion::cracks_per_m2() const { return Div(static_cast<double>(cracks), area_m2); }
double CrackRegion::length_per_m2() const { return Div(crack_length_m, area_m2); }
double CrackRegion::mean_width_mm() const { return Div(width_length_mm_m, crack_length_m); }

nlohmann::json CrackRegion::ToJson() const {
  nlohmann::json j = {{"u_begin_m", u_begin_m},
                      {"u_end_m", u_end_m},
                      {"area_m2", area_m2},
                      {"valid_blocks", valid_blocks},
                      {"crack_blocks", crack_blocks},
                      {"crack_block_fraction", crack_block_fraction()},
                      {"cracks", cracks},
                      {"cracks_per_m2", cracks_per_m2()},
                      {"crack_length_m", crack_length_m},
                      {"crack_length_m_per_m2", length_per_m2()},
                      {"mean_width_mm", mean_width_mm()},
                      {"max_density", max_density}};
  if (index >= 0) j["segment"] = index;
  return j;
}

int64_t SegmentOf(double x_px, const SurfaceFrame& frame, double segment_m) {
  const double u = frame.origin_u_m + x_px * frame.mm_per_pixel * 1e-3;
  return static_cast<int64_t>(std::floor(u / segment_m + 1e-9));
}

CrackRegionStats ComputeRegionStats(int64_t canvas_w, int block_size, const SurfaceFrame& frame,
                                    double segment_m, const TiledSummedAreaTable& crack_blocks,
                                    const TiledSummedAreaTable& valid_blocks,
                                    const CrackPolylineSet& polylines,
                                    const std::vector<double>& max_density) {
  CrackRegionStats s;
  s.segment_m = segment_m;
  const double px_m = frame.mm_per_pixel * 1e-3;
  const double block_area = (block_size * px_m) * (block_size * px_m);
  const int64_t first = SegmentOf(0, frame, segment_m);
  const int64_t last = SegmentOf(static_cast<double>(canvas_w - 1), frame, segment_m);
  for (int64_t k = first; k <= last; ++k) {
    CrackRegion r;
    r.index = k;
    r.u_begin_m = k * segment_m;
    r.u_end_m = (k + 1) * segment_m;
    s.segments.push_back(r);
  }
  // Blocks, by the segment of their centre: a run of block columns per segment.
  const int64_t bx_count = valid_blocks.width();
  int64_t run_start = 0;
  for (int64_t bx = 0; bx <= bx_count; ++bx) {
    const int64_t seg_here =
        bx < bx_count ? SegmentOf(bx * block_size + (block_size - 1) / 2.0, frame, segment_m) : 0;
    const int64_t seg_run =
        SegmentOf(run_start * block_size + (block_size - 1) / 2.0, frame, segment_m);
    if (bx == bx_count || seg_here != seg_run) {
      CrackRegion& r = s.segments[std::clamp<int64_t>(seg_run - first, 0,
                                                      static_cast<int64_t>(s.segments.size()) - 1)];
      r.valid_blocks +=
          std::llround(valid_blocks.WindowSum(run_start, 0, bx, valid_blocks.height()).value());
      r.crack_blocks +=
          std::llround(crack_blocks.WindowSum(run_start, 0, bx, crack_blocks.height()).value());
      run_start = bx;
    }
  }
  // Length split at segment boundaries; cracks by length-weighted centroid.
  std::map<int64_t, std::pair<double, double>> crack_centroid;  // crack -> (sum x * len, len)
  for (const CrackPolyline& pl : polylines.polylines) {
    for (size_t i = 1; i < pl.points.size(); ++i) {
      Eigen::Vector2d a = pl.points[i - 1], b = pl.points[i];
      if (a.x() > b.x()) std::swap(a, b);
      const double len = (b - a).norm() * px_m;
      crack_centroid[pl.crack].first += 0.5 * (a.x() + b.x()) * len;
      crack_centroid[pl.crack].second += len;
      // Walk the boundaries between a and b.
      double t0 = 0;
      while (t0 < 1) {
        const Eigen::Vector2d p = a + t0 * (b - a);
        const int64_t k = SegmentOf(p.x() + 1e-9, frame, segment_m);
        const double boundary_u = (k + 1) * segment_m;
        const double boundary_x = (boundary_u - frame.origin_u_m) / px_m;
        double t1 = 1;
        if (b.x() > boundary_x && b.x() != a.x()) t1 = (boundary_x - a.x()) / (b.x() - a.x());
        t1 = std::clamp(t1, t0, 1.0);
        CrackRegion& r = s.segments[std::clamp<int64_t>(
            k - first, 0, static_cast<int64_t>(s.segments.size()) - 1)];
        r.crack_length_m += (t1 - t0) * len;
        r.width_length_mm_m += (t1 - t0) * len * pl.mean_width_px * frame.mm_per_pixel;
        if (t1 <= t0) break;
        t0 = t1;
      }
    }
  }
  for (const auto& [crack, c] : crack_centroid) {
    const double x = c.second > 0 ? c.first / c.second : 0;
    const int64_t k = SegmentOf(x, frame, segment_m);
    s.segments[std::clamp<int64_t>(k - first, 0, static_cast<int64_t>(s.segments.size()) - 1)]
        .cracks++;
  }
  s.total.index = -1;
  s.total.u_begin_m = frame.origin_u_m;
  s.total.u_end_m = frame.origin_u_m + canvas_w * px_m;
  s.total.cracks = polylines.crack_count;
  for (size_t i = 0; i < s.segments.size(); ++i) {
    CrackRegion& r = s.segments[i];
    r.area_m2 = r.valid_blocks * block_area;
    r.max_density = i < max_density.size() ? max_density[i] : 0.0;
    s.total.valid_blocks += r.valid_blocks;
    s.total.crack_blocks += r.crack_blocks;
    s.total.crack_length_m += r.crack_length_m;
    s.total.width_length_mm_m += r.width_length_mm_m;
    s.total.max_density = std::max(s.total.max_density, r.max_density);
  }
  s.total.area_m2 = s.total.valid_blocks * block_area;
  return s;
}

nlohmann::json RegionStatsJson(const CrackRegionStats& stats, const nlohmann::json& extra) {
  nlohmann::json j = extra;
  j["segment_m"] = stats.segment_m;
  j["total"] = stats.total.ToJson();
  j["segments"] = nlohmann::json::array();
  for (const CrackRegion& r : stats.segments) j["segments"].push_back(r.ToJson());
  return j;
}

Status WriteRegionStatsJson(const std::filesystem::path& path, const CrackRegionStats& stats,
                            const nlohmann::json& extra) {
  return WriteFileAtomically(path, RegionStatsJson(stats, extra).dump(2) + "\n");
}

Status WriteRegionStatsCsv(const std::filesystem::path& path, const CrackRegionStats& stats) {
  std::ostringstream s;
  s << "segment,u_begin_m,u_end_m,area_m2,valid_blocks,crack_blocks,crack_block_fraction,"
       "cracks,cracks_per_m2,crack_length_m,crack_length_m_per_m2,mean_width_mm,max_density\n";
  auto row = [&](const std::string& name, const CrackRegion& r) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%s,%.4f,%.4f,%.6f,%lld,%lld,%.6f,%lld,%.4f,%.4f,%.4f,%.3f,%.6f\n", name.c_str(),
                  r.u_begin_m, r.u_end_m, r.area_m2, static_cast<long long>(r.valid_blocks),
                  static_cast<long long>(r.crack_blocks), r.crack_block_fraction(),
                  static_cast<long long>(r.cracks), r.cracks_per_m2(), r.crack_length_m,
                  r.length_per_m2(), r.mean_width_mm(), r.max_density);
    s << buf;
  };
  for (const CrackRegion& r : stats.segments) row(std::to_string(r.index), r);
  row("total", stats.total);
  return WriteFileAtomically(path, s.str());
}

}  // namespace soffit
