// The synthetic concrete soffit: its reflectance, cracks, survey markers and structure edges,
// evaluated pointwise from plane coordinates (u, v) in metres.
//
// Nothing is ever rasterised: Albedo(u, v, footprint) computes the mean reflectance over a
// pixel of side `footprint` centred on (u, v), so a camera image, a canvas tile of the true
// texture or a crack mask of any resolution is rendered by sampling, and a 10-gigapixel survey
// costs no more memory than a tiny one. Anti-aliasing is analytic: noise octaves fade out
// below the footprint's Nyquist limit, and every edge (crack, pore, grain, marker, bevel,
// board joint) is drawn by its coverage of the pixel.
//
// What is on the surface (docs/synthetic-survey.md has the details):
//   - cement paste tone over decimetres to millimetres, rough in places and smooth and nearly
//     featureless in others (as real concrete is, and as matching must cope with);
//   - sand and aggregate speckle, pores (bug holes), water/rust stains, efflorescence;
//   - formwork board joints, faint, along the span;
//   - chamfered structure edges ("bevels") along the span; both edges of each chamfer are
//     in StructureLines() and hence in Survey::lines;
//   - black/white circular survey markers (a black disc, a white ring, a black centre dot;
//     the centre is the marker position);
//   - cracks (crack_network.h), 0.1 to 3 mm wide.
//
// Thread safety: immutable after construction; every const member may be called from any
// number of threads. Memory: the crack network (about 100 bytes per crack vertex) plus a few
// kilobytes.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "io/survey.h"
#include "tools/synth/crack_network.h"
#include "tools/synth/noise_field.h"
#include "tools/synth/synth_params.h"

namespace soffit {

struct SynthMarker {
  std::string id;
  Eigen::Vector2d uv;  // centre on the plane, metres
  double diameter_m = 0;
};

// A chamfer band [v_m, v_m + width_m] along the whole span, brighter than the soffit because
// it faces the light.
struct SynthBevel {
  double v_m = 0;
  double width_m = 0;
};

// The surface's slowly varying fields (wavelengths of 5 cm and more): smooth at the scale of
// a pixel, so a renderer may sample them sparsely and interpolate (SynthImageRenderer does,
// every few pixels) before AlbedoWithBase() adds the detail.
struct SurfaceBase {
  double tone = 0;       // paste brightness variation
  double roughness = 0;  // where texture is rich (1) or sparse (0) — before thresholding
  double patch = 0;      // stains (high values) and efflorescence (low values)
  double grain = 0;      // formwork board grain, long along u
};

class SynthSurface {
 public:
  // Reflectances of the marker print.
  static constexpr double kMarkerBlack = 0.04;
  static constexpr double kMarkerWhite = 0.82;

  // The surface for `plane` (its extent bounds where cracks start and markers lie), drawn
  // from params.seed and the surface fields of `params`.
  SynthSurface(const SynthParams& params, const Plane& plane);

  // Mean linear RGB reflectance over the pixel of side `footprint_m` at (u, v), each in [0, 1].
  Eigen::Vector3d Albedo(double u, double v, double footprint_m) const {
    return AlbedoWithBase(u, v, footprint_m, SampleBase(u, v, footprint_m));
  }
  // The two halves of Albedo(): the slow fields, and everything else given them.
  SurfaceBase SampleBase(double u, double v, double footprint_m) const;
  Eigen::Vector3d AlbedoWithBase(double u, double v, double footprint_m,
                                 const SurfaceBase& base) const;
  // The true crack mask: the fraction of that pixel covered by crack.
  double CrackCoverage(double u, double v, double footprint_m) const {
    return cracks_.Coverage(u, v, footprint_m);
  }
  CrackSample SampleCracks(double u, double v, double footprint_m) const {
    return cracks_.Sample(u, v, footprint_m);
  }

  const Plane& plane() const { return plane_; }
  const CrackNetwork& cracks() const { return cracks_; }
  const std::vector<SynthMarker>& markers() const { return markers_; }
  const std::vector<SynthBevel>& bevels() const { return bevels_; }

  // The bevels' edges as 3D segments on the plane spanning its u extent, and the markers in
  // world coordinates: what goes into Survey::lines and Survey::markers.
  std::vector<StructureLine> StructureLines() const;
  std::vector<Marker> SurveyMarkers() const;

 private:
  // One layer of round grains on a grid of cells; each cell holds at most one grain, wholly
  // inside it, so a lookup touches one cell.
  struct GrainLayer {
    uint64_t seed;
    double cell_m;
    double inv_cell;
    double r_min, r_max;  // grain radius, metres
    double b_min, b_max;  // relative brightness change of a grain
    // The relative brightness change at (u, v) for a pixel of half-side h, with grains present
    // in a cell with the given probability.
    double Sample(double u, double v, double h, double probability) const;
  };

  double MarkerCoverage(double u, double v, double half_footprint, double* marker_light) const;

  Plane plane_;
  uint64_t seed_;
  double board_width_m_;
  double inv_board_width_;
  CrackNetwork cracks_;
  NoiseField tone_, roughness_, fine_, patches_, grain_;
  GrainLayer sand_, aggregate_, pores_;
  std::vector<SynthMarker> markers_;
  // Markers on a grid of cells of marker_spacing_; each cell holds at most one marker, wholly
  // inside it, so a lookup touches one cell.
  double marker_spacing_m_ = 1;
  double inv_marker_spacing_ = 1;
  int marker_cols_ = 0, marker_rows_ = 0;
  std::vector<int> marker_of_cell_;
  std::vector<SynthBevel> bevels_;
};

}  // namespace soffit
