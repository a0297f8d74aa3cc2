// Per-region crack statistics for inspection reports: the canvas cut into span segments
// (strips of `segment_m` along the surface's u axis, the span, aligned to u = 0), each with its
// surveyed area, crack blocks, cracks per square metre, total crack length and mean width, and
// the highest crack density; plus the whole canvas. Written as JSON and CSV.
//
// Attribution: a block belongs to the segment holding its centre; a crack (a connected set of
// polylines, crack_polylines.h) to the segment holding its length-weighted centroid; crack
// length is split exactly at segment boundaries. Area counts valid blocks only (no-data is
// not surveyed surface).
//
// Thread safety: pure functions. Memory: a few numbers per segment.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "engine/crack/crack_polylines.h"
#include "engine/crack/tiled_summed_area_table.h"
#include "io/status.h"

namespace soffit {

struct CrackRegion {
  int64_t index = 0;  // floor(u / segment_m); -1 for the whole canvas
  double u_begin_m = 0, u_end_m = 0;
  double area_m2 = 0;
  int64_t valid_blocks = 0;
  int64_t crack_blocks = 0;
  int64_t cracks = 0;
  double crack_length_m = 0;
  double width_length_mm_m = 0;  // sum of width x length, for the mean width
  double max_density = 0;

  double crack_block_fraction() const;
  double cracks_per_m2() const;
  double length_per_m2() const;
  double mean_width_mm() const;
  nlohmann::json ToJson() const;
};

struct CrackRegionStats {
  double segment_m = 1.0;
  std::vector<CrackRegion> segments;
  CrackRegion total;
};

// Segment index of canvas x (pixel centre) in the frame.
int64_t SegmentOf(double x_px, const SurfaceFrame& frame, double segment_m);

// `max_density` holds the highest density seen per segment (indexed from the first segment,
// SegmentOf(0)); it may be shorter (missing: 0).
CrackRegionStats ComputeRegionStats(int64_t canvas_w, int block_size, const SurfaceFrame& frame,
                                    double segment_m, const TiledSummedAreaTable& crack_blocks,
                                    const TiledSummedAreaTable& valid_blocks,
                                    const CrackPolylineSet& polylines,
                                    const std::vector<double>& max_density);

// `extra` with segment_m, total and segments added: what WriteRegionStatsJson writes.
nlohmann::json RegionStatsJson(const CrackRegionStats& stats, const nlohmann::json& extra);
Status WriteRegionStatsJson(const std::filesystem::path& path, const CrackRegionStats& stats,
                            const nlohmann::json& extra);
Status WriteRegionStatsCsv(const std::filesystem::path& path, const CrackRegionStats& stats);

}  // namespace soffit
