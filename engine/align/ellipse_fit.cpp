#include "engine/align/ellipse_fit.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

namespace soffit {
namespace {

// p_normalised = normaliser * p~: shifts `centre` to the origin and divides by `scale`.
Eigen::Matrix3d Normaliser(const Eigen::Vector2d& centre, double scale) {
  Eigen::Matrix3d n;
  n << 1 / scale, 0, -centre.x() / scale, 0, 1 / scale, -centre.y() / scale, 0, 0, 1;
  return n;
}

// Fills centre, axes and angle from `conic`; false when it is not a real ellipse.
bool CompleteEllipse(Ellipse* e) {
  Eigen::Matrix3d c = e->conic;
  Eigen::Matrix2d a = c.topLeftCorner<2, 2>();
  if (a.trace() < 0) {  // so that Distance() is positive outside
    c = -c;
    a = -a;
  }
  const double norm = c.norm();
  if (!(norm > 0) || !std::isfinite(norm)) return false;
  c /= norm;
  a /= norm;
  if (!(a.determinant() > 0)) return false;  // a parabola or a hyperbola
  const Eigen::Vector2d b = c.topRightCorner<2, 1>();
  const Eigen::Vector2d centre = -a.inverse() * b;
  const double value_at_centre = c(2, 2) + b.dot(centre);
  if (!(value_at_centre < 0)) return false;  // imaginary or a single point
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(a);
  const Eigen::Vector2d lambda = eig.eigenvalues();  // ascending: lambda(0) the major axis
  if (!(lambda(0) > 0)) return false;
  e->conic = c;
  e->centre = centre;
  e->semi_major = std::sqrt(-value_at_centre / lambda(0));
  e->semi_minor = std::sqrt(-value_at_centre / lambda(1));
  const Eigen::Vector2d major = eig.eigenvectors().col(0);
  e->angle_rad = std::atan2(major.y(), major.x());
  return std::isfinite(e->semi_major) && std::isfinite(e->semi_minor);
}

}  // namespace

double Ellipse::Distance(const Eigen::Vector2d& p) const {
  const Eigen::Vector3d ph(p.x(), p.y(), 1.0);
  const double q = ph.dot(conic * ph);
  const Eigen::Vector2d gradient =
      2 * (conic.topLeftCorner<2, 2>() * p + conic.topRightCorner<2, 1>());
  const double g = gradient.norm();
  return g > 0 ? q / g : std::numeric_limits<double>::infinity();
}

std::optional<Ellipse> FitEllipse(const std::vector<Eigen::Vector2d>& points) {
  const int n = static_cast<int>(points.size());
  if (n < 5) return std::nullopt;
  // Unit spread: the scatter matrices below mix fourth and zeroth powers of the coordinates,
  // which in raw pixels (thousands) would lose most of double's precision.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : points) mean += p;
  mean /= n;
  double spread = 0;
  for (const Eigen::Vector2d& p : points) spread += (p - mean).squaredNorm();
  spread = std::sqrt(spread / (2 * n));
  if (!(spread > 0)) return std::nullopt;

  Eigen::Matrix3d s1 = Eigen::Matrix3d::Zero(), s2 = Eigen::Matrix3d::Zero(),
                  s3 = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector2d& p : points) {
    const Eigen::Vector2d q = (p - mean) / spread;
    const Eigen::Vector3d quadratic(q.x() * q.x(), q.x() * q.y(), q.y() * q.y());
    const Eigen::Vector3d linear(q.x(), q.y(), 1.0);
    s1 += quadratic * quadratic.transpose();
    s2 += quadratic * linear.transpose();
    s3 += linear * linear.transpose();
  }
  Eigen::FullPivLU<Eigen::Matrix3d> s3_lu(s3);
  if (!s3_lu.isInvertible()) return std::nullopt;  // collinear points
  // Halir and Flusser: the linear coefficients are t * the quadratic ones, which leaves a 3x3
  // generalised eigenproblem under the ellipse constraint 4ac - b^2 = 1.
  const Eigen::Matrix3d t = -s3_lu.solve(s2.transpose());
  const Eigen::Matrix3d m = s1 + s2 * t;
  Eigen::Matrix3d reduced;
  reduced.row(0) = m.row(2) / 2;
  reduced.row(1) = -m.row(1);
  reduced.row(2) = m.row(0) / 2;
  Eigen::EigenSolver<Eigen::Matrix3d> eig(reduced);
  if (eig.info() != Eigen::Success) return std::nullopt;
  int best = -1;
  double best_constraint = 0;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3cd v = eig.eigenvectors().col(i);
    if (std::abs(eig.eigenvalues()(i).imag()) > 1e-9 * (1 + std::abs(eig.eigenvalues()(i)))) {
      continue;
    }
    const Eigen::Vector3d r = v.real();
    const double constraint = 4 * r(0) * r(2) - r(1) * r(1);
    if (constraint > best_constraint) {
      best_constraint = constraint;
      best = i;
    }
  }
  if (best < 0) return std::nullopt;
  const Eigen::Vector3d quadratic = eig.eigenvectors().col(best).real();
  const Eigen::Vector3d linear = t * quadratic;
  Eigen::Matrix3d c_normalised;
  c_normalised << quadratic(0), quadratic(1) / 2, linear(0) / 2,  //
      quadratic(1) / 2, quadratic(2), linear(1) / 2,              //
      linear(0) / 2, linear(1) / 2, linear(2);
  const Eigen::Matrix3d normaliser = Normaliser(mean, spread);
  Ellipse e;
  e.conic = normaliser.transpose() * c_normalised * normaliser;
  if (!CompleteEllipse(&e)) return std::nullopt;
  return e;
}

Ellipse EllipseFromParameters(const Eigen::Vector2d& centre, double semi_major, double semi_minor,
                              double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  const Eigen::Matrix2d a =
      r *
      Eigen::Vector2d(1 / (semi_major * semi_major), 1 / (semi_minor * semi_minor)).asDiagonal() *
      r.transpose();
  Ellipse e;
  e.conic.topLeftCorner<2, 2>() = a;
  e.conic.topRightCorner<2, 1>() = -a * centre;
  e.conic.bottomLeftCorner<1, 2>() = (-a * centre).transpose();
  e.conic(2, 2) = centre.dot(a * centre) - 1;
  CompleteEllipse(&e);
  return e;
}

std::optional<RobustEllipseFit> FitEllipseRobust(const std::vector<Eigen::Vector2d>& points,
                                                 double sigmas, double min_threshold_px) {
  std::optional<Ellipse> e = FitEllipse(points);
  if (!e) return std::nullopt;
  std::vector<int> inliers;
  std::vector<double> abs_distance(points.size());
  // Four rounds: a crack or a pore spoiling a stretch of edge usually goes in the first two.
  for (int round = 0; round < 4; ++round) {
    for (size_t i = 0; i < points.size(); ++i) abs_distance[i] = std::abs(e->Distance(points[i]));
    std::vector<double> sorted = abs_distance;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double robust_sigma = 1.4826 * sorted[sorted.size() / 2];
    const double threshold = std::max(sigmas * robust_sigma, min_threshold_px);
    std::vector<int> next;
    for (size_t i = 0; i < points.size(); ++i) {
      if (abs_distance[i] <= threshold) next.push_back(static_cast<int>(i));
    }
    if (next.size() < 5) return std::nullopt;
    if (next == inliers) break;
    inliers = std::move(next);
    std::vector<Eigen::Vector2d> kept;
    kept.reserve(inliers.size());
    for (int i : inliers) kept.push_back(points[i]);
    e = FitEllipse(kept);
    if (!e) return std::nullopt;
  }
  RobustEllipseFit fit;
  fit.ellipse = *e;
  double sum_sq = 0;
  for (int i : inliers) {
    const double d = e->Distance(points[i]);
    sum_sq += d * d;
  }
  fit.rms_px = std::sqrt(sum_sq / inliers.size());
  fit.inliers = std::move(inliers);
  return fit;
}

std::optional<Eigen::Vector2d> ProjectedCentreOfConcentricCircles(const Eigen::Matrix3d& conic_a,
                                                                  const Eigen::Matrix3d& conic_b) {
  Ellipse a;
  a.conic = conic_a;
  if (!CompleteEllipse(&a)) return std::nullopt;
  // Work where the ellipses are of unit size about the origin, so that inverting a conic in
  // pixel units (entries from 1 to 1e7) costs no precision.
  const Eigen::Matrix3d normaliser = Normaliser(a.centre, a.mean_radius());
  const Eigen::Matrix3d denormaliser = normaliser.inverse();
  const Eigen::Matrix3d ca = denormaliser.transpose() * conic_a * denormaliser;
  const Eigen::Matrix3d cb = denormaliser.transpose() * conic_b * denormaliser;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(ca);
  if (!lu.isInvertible()) return std::nullopt;
  Eigen::EigenSolver<Eigen::Matrix3d> eig(lu.solve(cb));
  if (eig.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector3cd lambda = eig.eigenvalues();
  int simple = -1;
  double best_gap = 0;
  for (int i = 0; i < 3; ++i) {
    const double gap = std::min(std::abs(lambda(i) - lambda((i + 1) % 3)),
                                std::abs(lambda(i) - lambda((i + 2) % 3)));
    if (gap > best_gap) {
      best_gap = gap;
      simple = i;
    }
  }
  const double scale = lambda.cwiseAbs().maxCoeff();
  // The double eigenvalue splits with noise; the simple one must stand well clear of both.
  if (simple < 0 || !(best_gap > 0.1 * scale) || std::abs(lambda(simple).imag()) > 1e-6 * scale) {
    return std::nullopt;
  }
  const Eigen::Vector3d v = denormaliser * eig.eigenvectors().col(simple).real();
  if (!(std::abs(v.z()) > 1e-9 * v.norm())) return std::nullopt;
  return Eigen::Vector2d(v.x() / v.z(), v.y() / v.z());
}

}  // namespace soffit
