#include "engine/align/marker_detector.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "engine/align/ellipse_fit.h"
#include "engine/check.h"

namespace soffit {
namespace {

// The Gaussian applied before edge profiles are sampled: it makes the bilinear interpolant
// smooth enough for a sub-pixel peak while moving a circle's edge inwards by only about
// sigma^2 / (2 r), the same all round, so that no centre shifts.
constexpr double kSmoothingSigmaPx = 1.0;
constexpr double kProfileStepPx = 0.25;
// Profiles reach halfway to the neighbouring edge on each side (neighbouring edges have
// opposite polarities, so what lies beyond only lowers the gradient a profile looks for), and
// at least kMinProfileHalfPx, so the initial ellipse (from the thresholded ring, a pixel or two
// off, more under motion blur) always has its edge inside.
constexpr double kProfileGapFraction = 0.5;
constexpr double kMinProfileHalfPx = 2.5;

std::string Bad(const char* field, const std::string& rule, double value) {
  std::ostringstream ss;
  ss << "MarkerDetectorOptions." << field << ": " << rule << ", got " << value;
  return ss.str();
}

// The three edges, from the inside out: the dot, the ring's outer edge, the disc's outer edge.
enum Edge { kDot = 0, kRing = 1, kOuter = 2 };
constexpr int kEdges = 3;

struct EdgeDesign {
  double ratio;     // radius / outer radius
  double gap_in;    // to the next edge inwards (or the centre), in outer radii
  double gap_out;   // to the next edge outwards, in outer radii
  double brighter;  // +1 when the outside of the edge is the brighter side, -1 otherwise
};

// Beyond the disc there is only concrete, so its profiles may reach out farther than in: a
// quarter radius holds the whole ramp of a motion blur as long as the dot is wide.
constexpr double kOuterGapOutRadii = 0.5;

std::array<EdgeDesign, kEdges> Design(const MarkerDetectorOptions& o) {
  std::array<EdgeDesign, kEdges> d;
  d[kDot] = {o.dot_ratio, o.dot_ratio, o.ring_ratio - o.dot_ratio, +1};
  d[kRing] = {o.ring_ratio, o.ring_ratio - o.dot_ratio, 1 - o.ring_ratio, -1};
  d[kOuter] = {1.0, 1 - o.ring_ratio, kOuterGapOutRadii, +1};
  return d;
}

struct Prediction {
  bool in_front = false;
  bool in_view = false;
  Eigen::Vector2d distorted = Eigen::Vector2d::Zero();
  double radius_px = 0;            // expected outer radius, undistorted pixels
  double radius_distorted_px = 0;  // the same as recorded, through the lens's local scale
};

Prediction Predict(const Camera& camera, const Pose& camera_from_world, const Marker& marker,
                   const MarkerDetectorOptions& o) {
  Prediction p;
  const Eigen::Vector3d in_camera = camera_from_world.Apply(marker.position);
  if (!(in_camera.z() > 1e-6)) return p;
  p.in_front = true;
  const Eigen::Vector2d undistorted(camera.fx * in_camera.x() / in_camera.z() + camera.cx,
                                    camera.fy * in_camera.y() / in_camera.z() + camera.cy);
  const double diameter = marker.diameter_m > 0 ? marker.diameter_m : o.default_diameter_m;
  p.radius_px = 0.5 * diameter * std::sqrt(camera.fx * camera.fy) / in_camera.z();
  // The distortion model is only meaningful near the frame: far outside it the polynomial may
  // fold points back in. So decide visibility on the undistorted frame's extent.
  Eigen::AlignedBox2d frame;
  for (int i = 0; i <= 2; ++i) {
    for (int j = 0; j <= 2; ++j) {
      frame.extend(camera.UndistortPixel(
          Eigen::Vector2d(0.5 * i * (camera.width - 1), 0.5 * j * (camera.height - 1))));
    }
  }
  const double reach = o.search_radius_px + p.radius_px;
  if (undistorted.x() < frame.min().x() - reach || undistorted.x() > frame.max().x() + reach ||
      undistorted.y() < frame.min().y() - reach || undistorted.y() > frame.max().y() + reach) {
    return p;
  }
  p.distorted = camera.DistortPixel(undistorted);
  const Eigen::Vector2d dx(p.radius_px, 0);
  p.radius_distorted_px =
      0.5 * (camera.DistortPixel(undistorted + dx) - camera.DistortPixel(undistorted - dx)).norm();
  const double margin = o.search_radius_px + p.radius_distorted_px;
  p.in_view = p.distorted.x() > -margin && p.distorted.x() < camera.width - 1 + margin &&
              p.distorted.y() > -margin && p.distorted.y() < camera.height - 1 + margin;
  return p;
}

struct Candidate {
  Eigen::Vector2d centre_distorted = Eigen::Vector2d::Zero();
  double radius_distorted_px = 0;  // outer radius as recorded (from the ring when cut)
  bool cut = false;                // reaches the frame border; `detection` is not filled
  MarkerDetection detection;       // `marker` and the prediction filled in later
};

// Bilinear sampling of a float image; the caller keeps (x, y) inside [0, w-1] x [0, h-1].
float Sample(const cv::Mat& f, double x, double y) {
  const int x0 = std::min(static_cast<int>(x), f.cols - 2);
  const int y0 = std::min(static_cast<int>(y), f.rows - 2);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = f.ptr<float>(y0) + x0;
  const float* r1 = f.ptr<float>(y0 + 1) + x0;
  return static_cast<float>((1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) +
                            fy * ((1 - fx) * r1[0] + fx * r1[1]));
}

// Measures one edge along the normals of `guess` (distorted pixels): the sub-pixel centroid of
// the gradient peak of the expected polarity on each profile, undistorted, then a robust
// ellipse. `smoothed` is the Gaussian-smoothed neighbourhood whose top-left pixel is `origin`.
std::optional<RobustEllipseFit> MeasureEdge(const cv::Mat& smoothed, const Eigen::Vector2d& origin,
                                            const Camera& camera, const Eigen::Vector2d& centre,
                                            double semi_a, double semi_b, double angle_rad,
                                            double brighter, double reach_in, double reach_out,
                                            const MarkerDetectorOptions& o) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  const int profiles =
      std::clamp(static_cast<int>(std::lround(2 * kPi * std::sqrt(semi_a * semi_b))), 32, 720);
  const int steps = static_cast<int>(std::ceil((reach_in + reach_out) / kProfileStepPx));
  std::vector<float> values(steps + 1);
  std::vector<double> gradient(steps + 1);
  std::vector<Eigen::Vector2d> points;
  std::vector<double> angles;
  for (int j = 0; j < profiles; ++j) {
    const double theta = 2 * kPi * j / profiles;
    const Eigen::Vector2d local(semi_a * std::cos(theta), semi_b * std::sin(theta));
    const Eigen::Vector2d on_edge =
        centre + Eigen::Vector2d(c * local.x() - s * local.y(), s * local.x() + c * local.y());
    const Eigen::Vector2d local_normal(std::cos(theta) / semi_a, std::sin(theta) / semi_b);
    Eigen::Vector2d normal(c * local_normal.x() - s * local_normal.y(),
                           s * local_normal.x() + c * local_normal.y());
    normal.normalize();
    const Eigen::Vector2d start = on_edge - reach_in * normal - origin;
    const Eigen::Vector2d end = on_edge + reach_out * normal - origin;
    // Near the frame border a profile may leave the frame: it is dropped, not clipped, so
    // every point comes from a whole profile.
    if (std::min({start.x(), start.y(), end.x(), end.y()}) < 0 ||
        std::max(start.x(), end.x()) > smoothed.cols - 1 ||
        std::max(start.y(), end.y()) > smoothed.rows - 1) {
      continue;
    }
    for (int i = 0; i <= steps; ++i) {
      const Eigen::Vector2d q = start + (i * kProfileStepPx) * normal;
      values[i] = Sample(smoothed, q.x(), q.y());
    }
    int peak = -1;
    double best = o.min_edge_gradient;
    for (int i = 1; i < steps; ++i) {
      gradient[i] = brighter * (values[i + 1] - values[i - 1]) / (2 * kProfileStepPx);
      if (gradient[i] > best) {
        best = gradient[i];
        peak = i;
      }
    }
    // A peak at the end of the profile is an edge outside it (or none): no point.
    if (peak <= 1 || peak >= steps - 1) continue;
    // The centroid of the peak above half its height: steadier under noise than a parabola
    // through three samples, and symmetric for a symmetric edge.
    int lo = peak, hi = peak;
    while (lo > 1 && gradient[lo - 1] > 0.5 * best) --lo;
    while (hi < steps - 1 && gradient[hi + 1] > 0.5 * best) ++hi;
    double sum_w = 0, sum_wt = 0;
    for (int i = lo; i <= hi; ++i) {
      const double w = gradient[i] - 0.5 * best;
      sum_w += w;
      sum_wt += w * (i * kProfileStepPx - reach_in);
    }
    const double t = sum_w > 0 ? sum_wt / sum_w : (peak * kProfileStepPx - reach_in);
    points.push_back(camera.UndistortPixel(on_edge + t * normal));
    angles.push_back(theta);
  }
  if (static_cast<int>(points.size()) < 5) return std::nullopt;
  std::optional<RobustEllipseFit> fit = FitEllipseRobust(points, 3.0, o.outlier_floor_px);
  if (!fit) return std::nullopt;
  if (fit->inliers.size() < o.min_edge_coverage * profiles) return std::nullopt;
  if (!(fit->rms_px <= o.max_ellipse_residual_px)) return std::nullopt;
  double largest_gap = 0;
  for (size_t k = 0; k < fit->inliers.size(); ++k) {
    const double a = angles[fit->inliers[k]];
    const double b = k + 1 < fit->inliers.size() ? angles[fit->inliers[k + 1]]
                                                 : angles[fit->inliers[0]] + 2 * kPi;
    largest_gap = std::max(largest_gap, b - a);
  }
  if (largest_gap > DegToRad(o.max_gap_deg)) return std::nullopt;
  return fit;
}

// Refines a candidate from the ellipse of its thresholded ring (distorted pixels, full frame).
// nullopt when it does not verify as a marker.
std::optional<Candidate> Refine(const GrayImageView& image, const Camera& camera,
                                const cv::RotatedRect& ring_guess, const MarkerDetectorOptions& o) {
  const std::array<EdgeDesign, kEdges> design = Design(o);
  const Eigen::Vector2d centre(ring_guess.center.x, ring_guess.center.y);
  const double ring_a = 0.5 * ring_guess.size.width, ring_b = 0.5 * ring_guess.size.height;
  const double angle = DegToRad(ring_guess.angle);
  const double outer_scale = 1.0 / o.ring_ratio;  // outer radius / ring radius
  const double outer_major = std::max(ring_a, ring_b) * outer_scale;
  const double outer_mean = std::sqrt(ring_a * ring_b) * outer_scale;

  Candidate cand;
  cand.centre_distorted = centre;
  cand.radius_distorted_px = outer_mean;
  std::array<double, kEdges> reach_in, reach_out;
  for (int k = 0; k < kEdges; ++k) {
    reach_in[k] = std::max(kMinProfileHalfPx, kProfileGapFraction * design[k].gap_in * outer_mean);
    reach_out[k] =
        std::max(kMinProfileHalfPx, kProfileGapFraction * design[k].gap_out * outer_mean);
  }
  // A marker is whole when its disc's edge, with the shortest profile and a margin, is in the
  // frame (profiles that reach farther out are dropped at the border). The smoothed
  // neighbourhood reaches a little beyond the profiles, clipped to the frame.
  const double margin = outer_major + kMinProfileHalfPx + o.border_margin_px;
  const double reach = outer_major + reach_out[kOuter] + 3 * kSmoothingSigmaPx + 2;
  if (centre.x() - margin < 0 || centre.y() - margin < 0 || centre.x() + margin > image.width - 1 ||
      centre.y() + margin > image.height - 1) {
    cand.cut = true;
    return cand;
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - reach)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - reach)));
  const int x1 = std::min(image.width - 1, static_cast<int>(std::ceil(centre.x() + reach)));
  const int y1 = std::min(image.height - 1, static_cast<int>(std::ceil(centre.y() + reach)));
  const cv::Mat pixels(y1 - y0 + 1, x1 - x0 + 1, CV_8U, const_cast<uint8_t*>(image.row(y0) + x0),
                       static_cast<size_t>(image.stride));
  cv::Mat smoothed;
  pixels.convertTo(smoothed, CV_32F);
  cv::GaussianBlur(smoothed, smoothed, cv::Size(0, 0), kSmoothingSigmaPx, kSmoothingSigmaPx,
                   cv::BORDER_REPLICATE);
  const Eigen::Vector2d origin(x0, y0);

  // The dot is the edge that blur along the track smears first (its diameter is 0.3 r, about
  // 18 px on a 120 px marker, the length of a bad motion blur): without it the ring and the
  // disc still fix the centre, and a blur symmetric about the centre does not move it.
  std::array<std::optional<RobustEllipseFit>, kEdges> edges;
  for (int k = 0; k < kEdges; ++k) {
    const double scale = design[k].ratio / o.ring_ratio;
    edges[k] = MeasureEdge(smoothed, origin, camera, centre, ring_a * scale, ring_b * scale, angle,
                           design[k].brighter, reach_in[k], reach_out[k], o);
    if (!edges[k] && k != kDot) return std::nullopt;
  }
  const double outer_radius = edges[kOuter]->ellipse.mean_radius();
  for (int k : {kDot, kRing}) {
    if (!edges[k]) continue;
    const double ratio = edges[k]->ellipse.mean_radius() / outer_radius;
    if (std::abs(ratio / design[k].ratio - 1) > o.ratio_tolerance) return std::nullopt;
  }
  double spread = 0;
  for (int a = 0; a < kEdges; ++a) {
    for (int b = a + 1; b < kEdges; ++b) {
      if (!edges[a] || !edges[b]) continue;
      spread = std::max(spread, (edges[a]->ellipse.centre - edges[b]->ellipse.centre).norm());
    }
  }
  if (spread > std::max(o.max_centre_spread_radii * outer_radius, 0.5)) return std::nullopt;

  // Inverse-variance weights: a circle fit's centre varies as rms^2 / (points / 2). The floor
  // keeps an edge that happens to fit very well from taking all the weight.
  Eigen::Vector2d weighted = Eigen::Vector2d::Zero();
  double sum_weights = 0, sum_sq = 0;
  int points = 0, fitted = 0;
  for (const std::optional<RobustEllipseFit>& e : edges) {
    if (!e) continue;
    const int n = static_cast<int>(e->inliers.size());
    const double rms = std::max(e->rms_px, 0.05);
    const double w = n / (rms * rms);
    weighted += w * e->ellipse.centre;
    sum_weights += w;
    sum_sq += e->rms_px * e->rms_px * n;
    points += n;
    ++fitted;
  }
  Eigen::Vector2d centre_undistorted = weighted / sum_weights;
  if (o.perspective_correction) {
    // The disc's and the ring's edges: the two largest, so the best-conditioned pair. Their
    // ellipse centres are displaced from the centre's image in proportion to the squared radius,
    // so it lies on their line, beyond the ring's centre by ring^2 / (1 - ring^2) of their
    // distance (0.56 for the 0.6 ring); a projective centre much farther from the mean than
    // that came from conics too noisy for it.
    const std::optional<Eigen::Vector2d> projected = ProjectedCentreOfConcentricCircles(
        edges[kOuter]->ellipse.conic, edges[kRing]->ellipse.conic);
    if (projected && (*projected - centre_undistorted).norm() <= 2 * spread + 0.5) {
      centre_undistorted = *projected;
    }
  }
  MarkerDetection& d = cand.detection;
  d.centre_undistorted = centre_undistorted;
  d.centre_distorted = camera.DistortPixel(centre_undistorted);
  d.radius_px = outer_radius;
  d.ellipse_residual_px = std::sqrt(sum_sq / points);
  d.centre_spread_px = spread;
  d.edge_points = points;
  d.edges = fitted;
  cand.centre_distorted = d.centre_distorted;
  return cand;
}

// A part of the frame to search, for markers whose expected outer radius (distorted pixels)
// lies in [radius_min, radius_max].
struct SearchWindow {
  cv::Rect rect;
  double radius_min = 0;
  double radius_max = 0;
};

// The markers' windows, overlapping ones merged into their bounding box so that no pixel is
// thresholded, and no target refined, twice.
std::vector<SearchWindow> MergeOverlapping(std::vector<SearchWindow> windows) {
  bool merged = true;
  while (merged) {
    merged = false;
    for (size_t a = 0; a < windows.size() && !merged; ++a) {
      for (size_t b = a + 1; b < windows.size() && !merged; ++b) {
        if ((windows[a].rect & windows[b].rect).empty()) continue;
        windows[a].rect |= windows[b].rect;
        windows[a].radius_min = std::min(windows[a].radius_min, windows[b].radius_min);
        windows[a].radius_max = std::max(windows[a].radius_max, windows[b].radius_max);
        windows.erase(windows.begin() + static_cast<std::ptrdiff_t>(b));
        merged = true;
      }
    }
  }
  return windows;
}

// Candidates in `window` (inside the frame): holes of dark components, of the ring's size, each
// holding a dark dot.
std::vector<Candidate> FindCandidates(const GrayImageView& image, const Camera& camera,
                                      const SearchWindow& search, const MarkerDetectorOptions& o) {
  const cv::Rect& window = search.rect;
  std::vector<Candidate> out;
  const cv::Mat pixels(window.height, window.width, CV_8U,
                       const_cast<uint8_t*>(image.row(window.y) + window.x),
                       static_cast<size_t>(image.stride));
  const double radius_mean = 0.5 * (search.radius_min + search.radius_max);
  int block = static_cast<int>(std::lround(o.threshold_block_radii * radius_mean));
  block = std::max(3, block | 1);
  cv::Mat dark;
  cv::adaptiveThreshold(pixels, dark, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, block,
                        o.threshold_offset);
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;  // next, previous, first child, parent
  cv::findContours(dark, contours, hierarchy, cv::RETR_TREE, cv::CHAIN_APPROX_NONE);

  const double ring_min = (1 - o.size_tolerance) * o.ring_ratio * search.radius_min - 1;
  const double ring_max = (1 + o.size_tolerance) * o.ring_ratio * search.radius_max + 1;
  const double dot_over_ring = o.dot_ratio / o.ring_ratio;
  for (size_t i = 0; i < contours.size(); ++i) {
    int depth = 0;
    for (int p = hierarchy[i][3]; p >= 0; p = hierarchy[p][3]) ++depth;
    if (depth % 2 == 0) continue;  // an outer boundary of a dark component, not a hole
    const std::vector<cv::Point>& hole = contours[i];
    if (hole.size() < 5) continue;
    const double hole_radius = std::sqrt(std::abs(cv::contourArea(hole)) / kPi);
    if (hole_radius < ring_min || hole_radius > ring_max) continue;
    const cv::Rect box = cv::boundingRect(hole);
    // A hole against the window's edge is a ring the window cut. At the frame border that is a
    // cut marker (reported not found); elsewhere the window is wide enough that such a target
    // lies beyond the search radius.
    if (box.x <= 0 || box.y <= 0 || box.x + box.width >= window.width ||
        box.y + box.height >= window.height) {
      continue;
    }
    const cv::Moments hm = cv::moments(hole);
    if (!(hm.m00 != 0)) continue;
    const cv::Point2d hole_centre(hm.m10 / hm.m00, hm.m01 / hm.m00);
    bool has_dot = false;
    for (int c = hierarchy[i][2]; c >= 0 && !has_dot; c = hierarchy[c][0]) {
      const double dot_radius = std::sqrt(std::abs(cv::contourArea(contours[c])) / kPi);
      const double ratio = dot_radius / hole_radius;
      // Loose below: motion blur as long as the dot is wide leaves a thin dark slit of it.
      if (ratio < 0.25 * dot_over_ring || ratio > 2 * dot_over_ring) continue;
      const cv::Moments dm = cv::moments(contours[c]);
      if (!(dm.m00 != 0)) continue;
      const cv::Point2d dot_centre(dm.m10 / dm.m00, dm.m01 / dm.m00);
      has_dot = cv::norm(dot_centre - hole_centre) < 0.25 * hole_radius;
    }
    if (!has_dot) continue;
    cv::RotatedRect guess = cv::fitEllipse(hole);
    const double a = guess.size.width, b = guess.size.height;
    if (!(std::min(a, b) >= 0.5 * std::max(a, b))) continue;  // beyond 60 degrees of tilt
    guess.center.x += static_cast<float>(window.x);
    guess.center.y += static_cast<float>(window.y);
    if (std::optional<Candidate> cand = Refine(image, camera, guess, o)) {
      out.push_back(std::move(*cand));
    }
  }
  return out;
}

}  // namespace

Status MarkerDetectorOptions::Check() const {
  if (!(search_radius_px > 0 && search_radius_px <= 1e5)) {
    return Status::Invalid(Bad("search_radius_px", "must be in (0, 1e5]", search_radius_px));
  }
  if (!(default_diameter_m > 0 && default_diameter_m <= 10)) {
    return Status::Invalid(Bad("default_diameter_m", "must be in (0, 10]", default_diameter_m));
  }
  if (!(size_tolerance > 0 && size_tolerance < 1)) {
    return Status::Invalid(Bad("size_tolerance", "must be in (0, 1)", size_tolerance));
  }
  if (!(dot_ratio > 0 && dot_ratio < ring_ratio)) {
    return Status::Invalid(Bad("dot_ratio", "must be in (0, ring_ratio)", dot_ratio));
  }
  if (!(ring_ratio > 0 && ring_ratio < 1)) {
    return Status::Invalid(Bad("ring_ratio", "must be in (0, 1)", ring_ratio));
  }
  if (!(ratio_tolerance > 0 && ratio_tolerance < 1)) {
    return Status::Invalid(Bad("ratio_tolerance", "must be in (0, 1)", ratio_tolerance));
  }
  if (!(threshold_offset >= 0 && threshold_offset < 255)) {
    return Status::Invalid(Bad("threshold_offset", "must be in [0, 255)", threshold_offset));
  }
  if (!(threshold_block_radii >= 1 && threshold_block_radii <= 10)) {
    return Status::Invalid(
        Bad("threshold_block_radii", "must be in [1, 10]", threshold_block_radii));
  }
  if (!(min_edge_gradient > 0)) {
    return Status::Invalid(Bad("min_edge_gradient", "must be positive", min_edge_gradient));
  }
  if (!(outlier_floor_px > 0)) {
    return Status::Invalid(Bad("outlier_floor_px", "must be positive", outlier_floor_px));
  }
  if (!(min_edge_coverage > 0 && min_edge_coverage <= 1)) {
    return Status::Invalid(Bad("min_edge_coverage", "must be in (0, 1]", min_edge_coverage));
  }
  if (!(max_gap_deg > 0 && max_gap_deg <= 360)) {
    return Status::Invalid(Bad("max_gap_deg", "must be in (0, 360]", max_gap_deg));
  }
  if (!(max_ellipse_residual_px > 0)) {
    return Status::Invalid(
        Bad("max_ellipse_residual_px", "must be positive", max_ellipse_residual_px));
  }
  if (!(max_centre_spread_radii > 0 && max_centre_spread_radii < 1)) {
    return Status::Invalid(
        Bad("max_centre_spread_radii", "must be in (0, 1)", max_centre_spread_radii));
  }
  if (!(border_margin_px >= 0)) {
    return Status::Invalid(Bad("border_margin_px", "must not be negative", border_margin_px));
  }
  if (!(consensus_tolerance_px > 0)) {
    return Status::Invalid(
        Bad("consensus_tolerance_px", "must be positive", consensus_tolerance_px));
  }
  if (!(ambiguity_ratio > 0 && ambiguity_ratio <= 1)) {
    return Status::Invalid(Bad("ambiguity_ratio", "must be in (0, 1]", ambiguity_ratio));
  }
  return Status::Ok();
}

const char* MarkerOutcomeName(MarkerOutcome outcome) {
  switch (outcome) {
    case MarkerOutcome::kDetected:
      return "detected";
    case MarkerOutcome::kBehindCamera:
      return "behind camera";
    case MarkerOutcome::kOutsideFrame:
      return "outside frame";
    case MarkerOutcome::kNotFound:
      return "not found";
    case MarkerOutcome::kCutByBorder:
      return "cut by the frame border";
    case MarkerOutcome::kAmbiguous:
      return "ambiguous";
  }
  return "not found";
}

std::vector<MarkerDetection> DetectMarkers(const GrayImageView& image, const Camera& camera,
                                           const Pose& world_from_camera,
                                           const std::vector<Marker>& markers,
                                           const MarkerDetectorOptions& options,
                                           std::vector<MarkerAttempt>* attempts) {
  const Status ok = options.Check();
  SOFFIT_CHECK(ok.ok(), ok.message());
  SOFFIT_CHECK(!image.empty() && image.width == camera.width && image.height == camera.height,
               "image is " << image.width << "x" << image.height << ", camera " << camera.id
                           << " is " << camera.width << "x" << camera.height);
  const Pose camera_from_world = world_from_camera.Inverse();
  const int n = static_cast<int>(markers.size());
  std::vector<Prediction> predictions(n);
  for (int m = 0; m < n; ++m) {
    predictions[m] = Predict(camera, camera_from_world, markers[m], options);
  }

  std::vector<SearchWindow> windows;
  for (int m = 0; m < n; ++m) {
    const Prediction& p = predictions[m];
    if (!p.in_view) continue;
    // Wide enough to hold the whole ring of a marker centred anywhere within the search radius,
    // even 30% larger than expected.
    const double half = options.search_radius_px + 1.5 * p.radius_distorted_px + kMinProfileHalfPx +
                        3 * kSmoothingSigmaPx;
    const int x0 = std::max(0, static_cast<int>(std::floor(p.distorted.x() - half)));
    const int y0 = std::max(0, static_cast<int>(std::floor(p.distorted.y() - half)));
    const int x1 = std::min(image.width, static_cast<int>(std::ceil(p.distorted.x() + half)) + 1);
    const int y1 = std::min(image.height, static_cast<int>(std::ceil(p.distorted.y() + half)) + 1);
    // Too thin a strip of frame holds no whole ring.
    if (x1 - x0 < 2 * options.ring_ratio * p.radius_distorted_px ||
        y1 - y0 < 2 * options.ring_ratio * p.radius_distorted_px) {
      continue;
    }
    windows.push_back(
        {cv::Rect(x0, y0, x1 - x0, y1 - y0), p.radius_distorted_px, p.radius_distorted_px});
  }
  std::vector<Candidate> candidates;
  for (const SearchWindow& w : MergeOverlapping(std::move(windows))) {
    for (Candidate& c : FindCandidates(image, camera, w, options)) {
      candidates.push_back(std::move(c));
    }
  }

  // Which candidates each marker may be: within the search radius and, when measured, of the
  // marker's expected size.
  std::vector<std::vector<int>> reachable(n);
  std::vector<Eigen::Vector2d> shifts;  // candidate - prediction, every such pair
  for (int m = 0; m < n; ++m) {
    const Prediction& p = predictions[m];
    if (!p.in_view) continue;
    for (int c = 0; c < static_cast<int>(candidates.size()); ++c) {
      const Candidate& cand = candidates[c];
      if ((cand.centre_distorted - p.distorted).norm() > options.search_radius_px) continue;
      const double measured = cand.cut ? cand.radius_distorted_px : cand.detection.radius_px;
      const double expected = cand.cut ? p.radius_distorted_px : p.radius_px;
      if (std::abs(measured / expected - 1) > options.size_tolerance) continue;
      reachable[m].push_back(c);
      shifts.push_back(cand.centre_distorted - p.distorted);
    }
  }
  // The candidate of marker m under `shift`: the nearest to the shifted prediction, or -1.
  auto candidate_under = [&](int m, const Eigen::Vector2d& shift) {
    int best = -1;
    double nearest = options.consensus_tolerance_px;
    for (int c : reachable[m]) {
      const double d = (candidates[c].centre_distorted - predictions[m].distorted - shift).norm();
      if (d <= nearest) {
        best = c;
        nearest = d;
      }
    }
    return best;
  };
  // A pose error moves every marker of a frame by nearly the same shift, so the shift that
  // explains the most markers identifies them, even where the error exceeds half their spacing.
  // Among equally well supported shifts the smallest wins, if it is clearly the smallest.
  std::vector<std::pair<int, Eigen::Vector2d>> supported;  // (support, shift)
  int best_support = 0;
  for (const Eigen::Vector2d& shift : shifts) {
    int support = 0;
    for (int m = 0; m < n; ++m) support += !reachable[m].empty() && candidate_under(m, shift) >= 0;
    best_support = std::max(best_support, support);
    supported.emplace_back(support, shift);
  }
  std::vector<Eigen::Vector2d> best_shifts;  // distinct ones, by increasing length
  std::sort(supported.begin(), supported.end(), [](const auto& a, const auto& b) {
    return a.second.squaredNorm() < b.second.squaredNorm();
  });
  for (const auto& [support, shift] : supported) {
    if (support < best_support) continue;
    const bool distinct =
        std::none_of(best_shifts.begin(), best_shifts.end(), [&](const Eigen::Vector2d& s) {
          return (s - shift).norm() <= options.consensus_tolerance_px;
        });
    if (distinct) best_shifts.push_back(shift);
  }
  const bool ambiguous = best_shifts.size() >= 2 &&
                         best_shifts[0].norm() > options.ambiguity_ratio * best_shifts[1].norm();

  std::vector<MarkerDetection> detections;
  if (attempts != nullptr) attempts->clear();
  for (int m = 0; m < n; ++m) {
    const Prediction& p = predictions[m];
    MarkerAttempt attempt;
    attempt.marker = m;
    attempt.predicted_distorted = p.distorted;
    attempt.candidates = static_cast<int>(reachable[m].size());
    const int c = best_shifts.empty() || ambiguous ? -1 : candidate_under(m, best_shifts[0]);
    if (!p.in_front) {
      attempt.outcome = MarkerOutcome::kBehindCamera;
    } else if (!p.in_view) {
      attempt.outcome = MarkerOutcome::kOutsideFrame;
    } else if (reachable[m].empty()) {
      attempt.outcome = MarkerOutcome::kNotFound;
    } else if (ambiguous) {
      attempt.outcome = MarkerOutcome::kAmbiguous;
    } else if (c < 0) {
      attempt.outcome = MarkerOutcome::kNotFound;
    } else if (candidates[c].cut) {
      attempt.outcome = MarkerOutcome::kCutByBorder;
    } else {
      attempt.outcome = MarkerOutcome::kDetected;
      MarkerDetection d = candidates[c].detection;
      d.marker = m;
      d.predicted_distorted = p.distorted;
      d.expected_radius_px = p.radius_px;
      detections.push_back(d);
    }
    if (attempts != nullptr) attempts->push_back(attempt);
  }
  return detections;
}

}  // namespace soffit
