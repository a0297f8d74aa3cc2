// The synthetic cracks: branching random-walk polylines on the survey plane, and their exact
// coverage of any pixel.
//
// A crack network is a main crack, centred on a random seed point and running mostly across
// the span (flexural cracks in a soffit do), with branches, and branches of branches. Each
// vertex carries the crack's full width (0.1 to 3 mm) and its contrast (the fraction of light
// it takes away when it fills a pixel). Coverage of a pixel of side `footprint` is the part of
// the pixel's extent across the crack that the crack fills: a crack narrower than a pixel is
// a faint line, not a gap or a full-strength jaggy — this is the ground-truth crack mask.
//
// Thread safety: immutable once built; Sample() is pure and may run on any number of threads.
// Memory: about 100 bytes per vertex plus a sparse index (only cells near a crack are
// stored, plus one bit per 1 cm cell of the cracks' bounding box), independent of the number
// of pixels anyone renders.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace soffit {

struct SynthCrackPolyline {
  int network = 0;  // the network (main crack and its branches) this polyline belongs to
  int parent = -1;  // index of the polyline it branches from; -1 for a main crack
  std::vector<Eigen::Vector2d> uv;  // vertices on the plane, metres
  std::vector<double> width_m;      // full crack width at each vertex
  std::vector<double> contrast;     // darkening at full coverage, in (0, 1)
};

struct CrackSample {
  double coverage = 0;   // fraction of the pixel covered by crack, [0, 1] (the truth mask)
  double darkening = 0;  // fraction of the pixel's light the cracks take away, [0, 1)
};

class CrackNetwork {
 public:
  static constexpr double kMinWidthM = 0.0001;
  static constexpr double kMaxWidthM = 0.003;

  CrackNetwork() = default;
  // Generates max(min_count, density * area) networks with seeds uniform over the rectangle
  // [u_min, u_max] x [v_min, v_max]; cracks may run past its edges.
  static CrackNetwork Generate(uint64_t seed, double u_min, double u_max, double v_min,
                               double v_max, double density_per_m2, int min_count);

  // Coverage and darkening of the pixel of side `footprint_m` centred on (u, v). Where cracks
  // cross or branch, the largest value wins (coverage is a union, not a sum).
  CrackSample Sample(double u, double v, double footprint_m) const;
  double Coverage(double u, double v, double footprint_m) const {
    return Sample(u, v, footprint_m).coverage;
  }

  const std::vector<SynthCrackPolyline>& polylines() const { return polylines_; }
  int network_count() const { return network_count_; }
  int64_t vertex_count() const;

 private:
  struct Segment {
    double ax, ay, dx, dy, inv_len2;  // start and direction
    double wa, wb, ca, cb;            // width and contrast at the two ends
  };

  void BuildIndex();
  void SampleCell(int64_t cx, int64_t cy, double u, double v, double half_footprint,
                  CrackSample* best) const;
  bool CellMaybeOccupied(int64_t cx, int64_t cy) const;

  std::vector<SynthCrackPolyline> polylines_;
  int network_count_ = 0;
  std::vector<Segment> segments_;
  // Cell -> [begin, end) into cell_segments_. Cells are kCellM square.
  std::unordered_map<uint64_t, std::pair<uint32_t, uint32_t>> cells_;
  std::vector<uint32_t> cell_segments_;
  // One bit per cell of the cracks' bounding box, so most pixels (no crack near) are
  // answered without touching the hash map.
  std::vector<uint64_t> occupied_bits_;
  int64_t bits_x0_ = 0, bits_y0_ = 0, bits_w_ = 0, bits_h_ = 0;
};

}  // namespace soffit
