#include "engine/render/footprint_index.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <tuple>
#include <utility>

#include "io/canvas.h"

namespace soffit {
namespace {

// Whether the segment a-b meets the closed box [x0, x1] x [y0, y1] (Liang-Barsky clipping).
bool SegmentMeetsBox(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double x0, double y0,
                     double x1, double y1) {
  double t0 = 0, t1 = 1;
  const double dx = b.x() - a.x(), dy = b.y() - a.y();
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a.x() - x0, x1 - a.x(), a.y() - y0, y1 - a.y()};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
  }
  return true;
}

// Even-odd point-in-polygon test.
bool PolygonContains(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  bool inside = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (p.x() < x) inside = !inside;
    }
  }
  return inside;
}

// The frame border of a w x h image, pixel centres, `n` samples per side, in frame order.
std::vector<Eigen::Vector2d> FrameBorder(int w, int h, int n) {
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(4 * static_cast<size_t>(n));
  const double xm = w - 1, ym = h - 1;
  for (int i = 0; i < n; ++i) pts.emplace_back(xm * i / n, 0.0);
  for (int i = 0; i < n; ++i) pts.emplace_back(xm, ym * i / n);
  for (int i = 0; i < n; ++i) pts.emplace_back(xm * (n - i) / n, ym);
  for (int i = 0; i < n; ++i) pts.emplace_back(0.0, ym * (n - i) / n);
  return pts;
}

}  // namespace

Status FootprintIndexOptions::Check() const {
  if (samples_per_side < 2) {
    return Status::Invalid("footprint index: samples_per_side must be >= 2, got " +
                           std::to_string(samples_per_side));
  }
  if (!(margin_px >= 0) || !std::isfinite(margin_px)) {
    return Status::Invalid("footprint index: margin_px must be >= 0");
  }
  return Status::Ok();
}

bool FootprintIndex::PolygonMeetsRect(const std::vector<Eigen::Vector2d>& polygon, double x0,
                                      double y0, double x1, double y1) {
  if (polygon.empty()) return false;
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    if (SegmentMeetsBox(polygon[j], polygon[i], x0, y0, x1, y1)) return true;
  }
  // No edge meets the box: either the box lies wholly inside the polygon or they are apart.
  return PolygonContains(polygon, {x0, y0});
}

Result<FootprintIndex> FootprintIndex::Build(const Alignment& alignment,
                                             const std::vector<Camera>& cameras,
                                             const FootprintIndexOptions& options) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  FootprintIndex index;
  index.options_ = options;
  index.slot_of_image_.assign(alignment.images.size(), -1);
  for (const AlignedImage& im : alignment.images) {
    if (!im.placed) continue;
    const std::string where = "images[" + std::to_string(im.index) + "]";
    if (im.camera < 0 || im.camera >= static_cast<int>(cameras.size())) {
      return Status::Invalid(where + ".camera: camera " + std::to_string(im.camera) +
                             " is not in the survey (" + std::to_string(cameras.size()) +
                             " cameras)");
    }
    const Camera& cam = cameras[im.camera];
    if (cam.width < 2 || cam.height < 2) {
      return Status::Invalid(where + ".camera: camera \"" + cam.id + "\" has no image size");
    }
    Footprint fp;
    fp.image = im.index;
    const Eigen::Matrix3d& h = im.canvas_from_image;
    // The sign of w at the frame centre is the side the canvas is on; a border point on the
    // other side (or at infinity) means the frame reaches the horizon.
    const Eigen::Vector2d centre =
        cam.UndistortPixel({0.5 * (cam.width - 1), 0.5 * (cam.height - 1)});
    const double w_centre = (h * centre.homogeneous()).z();
    for (const Eigen::Vector2d& b : FrameBorder(cam.width, cam.height, options.samples_per_side)) {
      const Eigen::Vector3d q = h * cam.UndistortPixel(b).homogeneous();
      if (!(q.z() * w_centre > 0) || !std::isfinite(q.x() / q.z()) ||
          !std::isfinite(q.y() / q.z())) {
        return Status::Invalid(where +
                               ".canvas_from_image: the frame border maps to infinity "
                               "(the image would see the horizon)");
      }
      fp.polygon.emplace_back(q.x() / q.z(), q.y() / q.z());
    }
    fp.min_x = fp.max_x = fp.polygon[0].x();
    fp.min_y = fp.max_y = fp.polygon[0].y();
    double area2 = 0;
    for (size_t i = 0, j = fp.polygon.size() - 1; i < fp.polygon.size(); j = i++) {
      const Eigen::Vector2d& p = fp.polygon[i];
      fp.min_x = std::min(fp.min_x, p.x());
      fp.max_x = std::max(fp.max_x, p.x());
      fp.min_y = std::min(fp.min_y, p.y());
      fp.max_y = std::max(fp.max_y, p.y());
      area2 += fp.polygon[j].x() * p.y() - p.x() * fp.polygon[j].y();
    }
    fp.area_px = 0.5 * std::abs(area2);
    // Local scale from a one-pixel step around the centre, through the lens and the mapping.
    const auto canvas_of = [&](double x, double y) {
      return ApplyHomography(h, cam.UndistortPixel({x, y}));
    };
    const Eigen::Vector2d c0 = canvas_of(0.5 * cam.width, 0.5 * cam.height);
    const Eigen::Vector2d cx = canvas_of(0.5 * cam.width + 1, 0.5 * cam.height) - c0;
    const Eigen::Vector2d cy = canvas_of(0.5 * cam.width, 0.5 * cam.height + 1) - c0;
    fp.canvas_per_image_px = std::sqrt(std::abs(cx.x() * cy.y() - cx.y() * cy.x()));
    if (!(fp.canvas_per_image_px > 0) || !std::isfinite(fp.canvas_per_image_px)) {
      return Status::Invalid(where + ".canvas_from_image: degenerate at the frame centre");
    }
    index.slot_of_image_[im.index] = static_cast<int>(index.footprints_.size());
    index.footprints_.push_back(std::move(fp));
  }
  if (index.footprints_.empty()) return index;

  // Cells about half the median footprint side: a tile-sized query then visits a handful.
  std::vector<double> sides;
  double gx0 = std::numeric_limits<double>::max(), gy0 = gx0;
  double gx1 = std::numeric_limits<double>::lowest(), gy1 = gx1;
  for (const Footprint& fp : index.footprints_) {
    sides.push_back(std::min(fp.max_x - fp.min_x, fp.max_y - fp.min_y));
    gx0 = std::min(gx0, fp.min_x);
    gy0 = std::min(gy0, fp.min_y);
    gx1 = std::max(gx1, fp.max_x);
    gy1 = std::max(gy1, fp.max_y);
  }
  std::nth_element(sides.begin(), sides.begin() + sides.size() / 2, sides.end());
  index.cell_ = std::max<int64_t>(16, static_cast<int64_t>(sides[sides.size() / 2] / 2));
  const double m = options.margin_px + 1;
  index.origin_x_ = static_cast<int64_t>(std::floor(gx0 - m));
  index.origin_y_ = static_cast<int64_t>(std::floor(gy0 - m));
  const auto cells_for = [&](int64_t cell) {
    return std::pair<int64_t, int64_t>{
        static_cast<int64_t>(std::ceil((gx1 + m - index.origin_x_) / cell)) + 1,
        static_cast<int64_t>(std::ceil((gy1 + m - index.origin_y_) / cell)) + 1};
  };
  auto [nx, ny] = cells_for(index.cell_);
  while (nx * ny > kMaxCells) {
    index.cell_ *= 2;
    std::tie(nx, ny) = cells_for(index.cell_);
  }
  index.cells_x_ = nx;
  index.cells_y_ = ny;

  // Two passes (count, then fill) give compressed rows without per-cell vectors.
  const auto cell_range = [&](const Footprint& fp, int64_t* cx0, int64_t* cy0, int64_t* cx1,
                              int64_t* cy1) {
    const double mm = options.margin_px;
    *cx0 = std::clamp<int64_t>(
        static_cast<int64_t>(std::floor((fp.min_x - mm - index.origin_x_) / index.cell_)), 0,
        nx - 1);
    *cy0 = std::clamp<int64_t>(
        static_cast<int64_t>(std::floor((fp.min_y - mm - index.origin_y_) / index.cell_)), 0,
        ny - 1);
    *cx1 = std::clamp<int64_t>(
        static_cast<int64_t>(std::floor((fp.max_x + mm - index.origin_x_) / index.cell_)), 0,
        nx - 1);
    *cy1 = std::clamp<int64_t>(
        static_cast<int64_t>(std::floor((fp.max_y + mm - index.origin_y_) / index.cell_)), 0,
        ny - 1);
  };
  index.cell_begin_.assign(static_cast<size_t>(nx * ny + 1), 0);
  for (const Footprint& fp : index.footprints_) {
    int64_t a, b, c, d;
    cell_range(fp, &a, &b, &c, &d);
    for (int64_t cy = b; cy <= d; ++cy) {
      for (int64_t cx = a; cx <= c; ++cx)
        ++index.cell_begin_[static_cast<size_t>(cy * nx + cx + 1)];
    }
  }
  for (size_t i = 1; i < index.cell_begin_.size(); ++i) {
    index.cell_begin_[i] += index.cell_begin_[i - 1];
  }
  index.cell_slots_.resize(index.cell_begin_.back());
  std::vector<uint32_t> fill(index.cell_begin_.begin(), index.cell_begin_.end() - 1);
  for (size_t s = 0; s < index.footprints_.size(); ++s) {
    int64_t a, b, c, d;
    cell_range(index.footprints_[s], &a, &b, &c, &d);
    for (int64_t cy = b; cy <= d; ++cy) {
      for (int64_t cx = a; cx <= c; ++cx) {
        index.cell_slots_[fill[static_cast<size_t>(cy * nx + cx)]++] = static_cast<int32_t>(s);
      }
    }
  }
  return index;
}

void FootprintIndex::Query(const PixelRect& rect, std::vector<int>* out) const {
  out->clear();
  if (rect.empty() || footprints_.empty()) return;
  const double mm = options_.margin_px;
  const double x0 = rect.x - mm, y0 = rect.y - mm;
  const double x1 = rect.x_end() - 1 + mm, y1 = rect.y_end() - 1 + mm;
  const auto cell_of = [&](double v, int64_t origin, int64_t n) {
    return std::clamp<int64_t>(static_cast<int64_t>(std::floor((v - origin) / cell_)), 0, n - 1);
  };
  if (x1 < origin_x_ || y1 < origin_y_ || x0 > origin_x_ + cells_x_ * cell_ ||
      y0 > origin_y_ + cells_y_ * cell_) {
    return;
  }
  const int64_t cx0 = cell_of(x0, origin_x_, cells_x_), cx1 = cell_of(x1, origin_x_, cells_x_);
  const int64_t cy0 = cell_of(y0, origin_y_, cells_y_), cy1 = cell_of(y1, origin_y_, cells_y_);
  std::vector<int32_t> slots;
  for (int64_t cy = cy0; cy <= cy1; ++cy) {
    for (int64_t cx = cx0; cx <= cx1; ++cx) {
      const size_t c = static_cast<size_t>(cy * cells_x_ + cx);
      slots.insert(slots.end(), cell_slots_.begin() + cell_begin_[c],
                   cell_slots_.begin() + cell_begin_[c + 1]);
    }
  }
  std::sort(slots.begin(), slots.end());
  slots.erase(std::unique(slots.begin(), slots.end()), slots.end());
  for (int32_t s : slots) {
    const Footprint& fp = footprints_[s];
    if (fp.max_x < x0 || fp.min_x > x1 || fp.max_y < y0 || fp.min_y > y1) continue;
    // The grown polygon meets the rectangle exactly when the polygon meets the grown
    // rectangle, up to rounded corners of the margin, which only makes the test looser.
    if (PolygonMeetsRect(fp.polygon, x0, y0, x1, y1)) out->push_back(fp.image);
  }
}

const Footprint* FootprintIndex::footprint(int image) const {
  if (image < 0 || image >= static_cast<int>(slot_of_image_.size())) return nullptr;
  const int s = slot_of_image_[image];
  return s < 0 ? nullptr : &footprints_[s];
}

std::vector<double> FootprintIndex::OverlapWidths() const {
  std::vector<double> widths;
  std::vector<int> near;
  for (const Footprint& a : footprints_) {
    const PixelRect box{static_cast<int64_t>(std::floor(a.min_x)),
                        static_cast<int64_t>(std::floor(a.min_y)),
                        static_cast<int64_t>(std::ceil(a.max_x - std::floor(a.min_x))) + 1,
                        static_cast<int64_t>(std::ceil(a.max_y - std::floor(a.min_y))) + 1};
    Query(box, &near);
    for (int j : near) {
      if (j <= a.image) continue;
      const Footprint& b = *footprint(j);
      const double w = std::min(a.max_x, b.max_x) - std::max(a.min_x, b.min_x);
      const double h = std::min(a.max_y, b.max_y) - std::max(a.min_y, b.min_y);
      if (w > 0 && h > 0) widths.push_back(std::min(w, h));
    }
  }
  std::sort(widths.begin(), widths.end());
  return widths;
}

}  // namespace soffit
