#include "engine/render/photometric.h"

#include <ceres/ceres.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "engine/render/image_mapping.h"
#include "engine/render/photometric_costs.h"
#include "engine/render/source_image.h"

namespace soffit {
namespace {

using photometric_internal::CrossCameraRatioCost;
using photometric_internal::SameCameraRatioCost;
using photometric_internal::ZeroPriorCost;

// An image reduced to box means of `f` x `f` recorded pixels, in linear light. Cell (i, j)
// covers pixels [i f, (i + 1) f) x [j f, (j + 1) f), so its centre is pixel (i + 0.5) f - 0.5;
// the last partial row and column of cells are left out (they would have another centre).
struct Thumbnail {
  int f = 1;
  int cols = 0;
  int rows = 0;
  std::vector<float> rgb;

  // Bilinear lookup at recorded pixel (px, py); false outside the cell centres' hull.
  bool Sample(double px, double py, Eigen::Vector3d* out) const {
    const double tx = (px + 0.5) / f - 0.5, ty = (py + 0.5) / f - 0.5;
    if (!(tx >= 0 && ty >= 0 && tx <= cols - 1 && ty <= rows - 1)) return false;
    // cols, rows >= 2 (MakeThumbnail), so the 2x2 neighbourhood always exists.
    const int x0 = std::min(static_cast<int>(tx), cols - 2);
    const int y0 = std::min(static_cast<int>(ty), rows - 2);
    const int x1 = x0 + 1, y1 = y0 + 1;
    const double fx = tx - x0, fy = ty - y0;
    for (int c = 0; c < 3; ++c) {
      const auto at = [&](int x, int y) {
        return rgb[(static_cast<size_t>(y) * cols + x) * 3 + c];
      };
      const double top = at(x0, y0) + fx * (at(x1, y0) - at(x0, y0));
      const double bottom = at(x0, y1) + fx * (at(x1, y1) - at(x0, y1));
      (*out)[c] = top + fy * (bottom - top);
    }
    return true;
  }
};

Status MakeThumbnail(const SourceImage& src, const ImageReader& reader, int cells, Thumbnail* t) {
  t->f =
      std::max<int>(1, static_cast<int>((std::max(src.width(), src.height()) + cells - 1) / cells));
  t->cols = static_cast<int>(src.width() / t->f);
  t->rows = static_cast<int>(src.height() / t->f);
  if (t->cols < 2 || t->rows < 2) {
    return Status::Invalid(src.file().string() + ": image too small for photometric estimation");
  }
  t->rgb.assign(static_cast<size_t>(t->cols) * t->rows * 3, 0.0f);
  const float* decode = src.decode_table();
  const int64_t band_w = static_cast<int64_t>(t->cols) * t->f;
  std::vector<uint16_t> band(static_cast<size_t>(band_w * t->f * 3));
  const auto* band8 = reinterpret_cast<const uint8_t*>(band.data());
  std::vector<double> acc(static_cast<size_t>(t->cols) * 3);
  const double inv = 1.0 / (static_cast<double>(t->f) * t->f);
  // Top to bottom, one band of cell rows at a time: untiled sources decode each row once.
  for (int j = 0; j < t->rows; ++j) {
    SOFFIT_RETURN_IF_ERROR(
        src.ReadRgb(reader, 0, 0, static_cast<int64_t>(j) * t->f, band_w, t->f, band.data()));
    std::fill(acc.begin(), acc.end(), 0.0);
    for (int64_t i = 0; i < band_w * t->f; ++i) {
      double* a = &acc[static_cast<size_t>((i % band_w) / t->f) * 3];
      for (int c = 0; c < 3; ++c) {
        a[c] += decode[src.eight_bit() ? band8[3 * i + c] : band[static_cast<size_t>(3 * i + c)]];
      }
    }
    for (int i = 0; i < t->cols * 3; ++i) {
      t->rgb[static_cast<size_t>(j) * t->cols * 3 + i] = static_cast<float>(acc[i] * inv);
    }
  }
  return Status::Ok();
}

// One overlap point: images a < b, the log ratio per channel, both squared radii.
struct OverlapPoint {
  int a = 0;
  int b = 0;
  Eigen::Vector3d log_ratio = Eigen::Vector3d::Zero();
  double ra2 = 0;
  double rb2 = 0;
};

uint64_t Fnv1a(uint64_t h, const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

template <typename T>
uint64_t HashValue(uint64_t h, const T& v) {
  return Fnv1a(h, &v, sizeof(v));
}

uint64_t HashString(uint64_t h, const std::string& s) {
  h = HashValue(h, s.size());
  return Fnv1a(h, s.data(), s.size());
}

}  // namespace

PhotometricModel PhotometricModel::Identity(int cameras, int images) {
  PhotometricModel m;
  m.cameras.assign(static_cast<size_t>(cameras), VignettingModel{});
  m.gains.assign(static_cast<size_t>(images), Eigen::Vector3d::Ones());
  return m;
}

Status PhotometricOptions::Check() const {
  const std::string where = "photometric options: ";
  if (thumbnail_cells < 8) return Status::Invalid(where + "thumbnail_cells must be >= 8");
  if (max_points_per_pair < 8) return Status::Invalid(where + "max_points_per_pair must be >= 8");
  if (!(min_linear > 0 && max_linear > min_linear && max_linear <= 1)) {
    return Status::Invalid(where + "need 0 < min_linear < max_linear <= 1");
  }
  if (!(gain_prior_sigma > 0) || !(vignetting_prior_sigma > 0) || !(loss_scale > 0)) {
    return Status::Invalid(where + "prior sigmas and the loss scale must be > 0");
  }
  if (max_iterations < 1) return Status::Invalid(where + "max_iterations must be >= 1");
  return Status::Ok();
}

namespace {

// The images whose footprints' bounding boxes may overlap fa's (a superset: callers test
// BoxesOverlap).
void QueryNear(const FootprintIndex& index, const Footprint& fa, std::vector<int>* near) {
  index.Query({static_cast<int64_t>(std::floor(fa.min_x)), static_cast<int64_t>(std::floor(fa.min_y)),
               static_cast<int64_t>(std::ceil(fa.max_x - fa.min_x)) + 2,
               static_cast<int64_t>(std::ceil(fa.max_y - fa.min_y)) + 2},
              near);
}

bool BoxesOverlap(const Footprint& fa, const Footprint& fb) {
  const double x0 = std::max(fa.min_x, fb.min_x), x1 = std::min(fa.max_x, fb.max_x);
  const double y0 = std::max(fa.min_y, fb.min_y), y1 = std::min(fa.max_y, fb.max_y);
  return x1 > x0 && y1 > y0;
}

// Points per pair: the option, or fewer when all pairs together would pass max_points. What
// the result depends on, so the fingerprint hashes this rather than max_points (a budget that
// does not bind then changes nothing).
double PointsPerPair(const FootprintIndex& index, const PhotometricOptions& options) {
  double points_per_pair = options.max_points_per_pair;
  if (options.max_points <= 0) return points_per_pair;
  int64_t pairs = 0;
  std::vector<int> near;
  for (const Footprint& fa : index.footprints()) {
    QueryNear(index, fa, &near);
    for (int b : near) pairs += b > fa.image && BoxesOverlap(fa, *index.footprint(b));
  }
  if (pairs == 0) return points_per_pair;
  return std::clamp(static_cast<double>(options.max_points / pairs), 8.0, points_per_pair);
}

}  // namespace

std::string PhotometricFingerprint(const PhotometricInputs& in, const PhotometricOptions& o) {
  uint64_t h = 1469598103934665603ull;
  h = HashString(h, "soffit-photometric-1");
  for (const Camera& c : *in.cameras) {
    for (double v :
         {double(c.width), double(c.height), c.fx, c.fy, c.cx, c.cy, c.k1, c.k2, c.p1, c.p2}) {
      h = HashValue(h, v);
    }
  }
  for (const AlignedImage& im : in.alignment->images) {
    h = HashString(h, im.path);
    h = HashValue(h, im.camera);
    h = HashValue(h, im.placed);
    for (int i = 0; i < 9; ++i) h = HashValue(h, im.canvas_from_image.data()[i]);
    std::error_code ec;
    const std::filesystem::path& f = (*in.files)[static_cast<size_t>(im.index)];
    const auto size = std::filesystem::file_size(f, ec);
    h = HashValue(h, ec ? uint64_t{0} : static_cast<uint64_t>(size));
    const auto mtime = std::filesystem::last_write_time(f, ec);
    h = HashValue(h, ec ? int64_t{0} : static_cast<int64_t>(mtime.time_since_epoch().count()));
  }
  for (double v :
       {double(o.thumbnail_cells), PointsPerPair(*in.footprints, o), o.min_linear, o.max_linear,
        double(o.estimate_vignetting), double(o.estimate_gains), o.gain_prior_sigma,
        o.vignetting_prior_sigma, o.loss_scale, double(o.max_iterations)}) {
    h = HashValue(h, v);
  }
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

Result<PhotometricModel> EstimatePhotometric(const PhotometricInputs& in,
                                             const PhotometricOptions& options,
                                             PhotometricSummary* summary_out) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const Alignment& alignment = *in.alignment;
  const std::vector<Camera>& cameras = *in.cameras;
  const int n = static_cast<int>(alignment.images.size());
  PhotometricModel model = PhotometricModel::Identity(static_cast<int>(cameras.size()), n);
  PhotometricSummary summary;
  const std::vector<Footprint>& fps = in.footprints->footprints();
  summary.images = static_cast<int>(fps.size());
  if (fps.empty() || (!options.estimate_gains && !options.estimate_vignetting)) {
    if (summary_out != nullptr) *summary_out = summary;
    return model;
  }

  // Thumbnails, one image per task.
  std::vector<Thumbnail> thumbs(static_cast<size_t>(n));
  std::vector<ImageMapping> maps(static_cast<size_t>(n));
  std::vector<Status> errors(fps.size());
  tbb::parallel_for(size_t{0}, fps.size(), [&](size_t s) {
    const AlignedImage& im = alignment.images[static_cast<size_t>(fps[s].image)];
    const Camera& cam = cameras[static_cast<size_t>(im.camera)];
    maps[static_cast<size_t>(im.index)] = ImageMapping(cam, im.canvas_from_image);
    Result<SourceImage> src = SourceImage::Open(
        *in.reader, (*in.files)[static_cast<size_t>(im.index)], cam.width, cam.height);
    if (!src.ok()) {
      errors[s] = src.status();
      return;
    }
    errors[s] = MakeThumbnail(*src, *in.reader, options.thumbnail_cells,
                              &thumbs[static_cast<size_t>(im.index)]);
    if (in.progress != nullptr) in.progress->Advance();
  });
  for (const Status& s : errors) SOFFIT_RETURN_IF_ERROR(s);
  for (const Thumbnail& t : thumbs)
    summary.thumbnail_bytes += static_cast<int64_t>(t.rgb.size() * 4);

  const double points_per_pair = PointsPerPair(*in.footprints, options);
  summary.points_per_pair = points_per_pair;

  // Overlap points per pair, the pairs of footprint s with later images, in parallel; kept in
  // footprint order so the problem (and so the result) is the same on any thread count.
  std::vector<std::vector<OverlapPoint>> per_slot(fps.size());
  tbb::parallel_for(size_t{0}, fps.size(), [&](size_t s) {
    const Footprint& fa = fps[s];
    std::vector<int> near;
    QueryNear(*in.footprints, fa, &near);
    const int a = fa.image;
    const Thumbnail& ta = thumbs[static_cast<size_t>(a)];
    const Camera& ca = cameras[static_cast<size_t>(alignment.images[a].camera)];
    for (int b : near) {
      if (b <= a) continue;
      const Footprint& fb = *in.footprints->footprint(b);
      const Thumbnail& tb = thumbs[static_cast<size_t>(b)];
      const Camera& cb = cameras[static_cast<size_t>(alignment.images[b].camera)];
      const double x0 = std::max(fa.min_x, fb.min_x), x1 = std::min(fa.max_x, fb.max_x);
      const double y0 = std::max(fa.min_y, fb.min_y), y1 = std::min(fa.max_y, fb.max_y);
      if (!(x1 > x0 && y1 > y0)) continue;
      // About one thumbnail cell apart on the canvas, coarser when that gives too many.
      double step = std::max(ta.f * fa.canvas_per_image_px, tb.f * fb.canvas_per_image_px);
      const double cells = ((x1 - x0) / step) * ((y1 - y0) / step);
      if (cells > points_per_pair) step *= std::sqrt(cells / points_per_pair);
      const int nx = std::max(1, static_cast<int>((x1 - x0) / step));
      const int ny = std::max(1, static_cast<int>((y1 - y0) / step));
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) {
          const double x = x0 + (i + 0.5) * (x1 - x0) / nx;
          const double y = y0 + (j + 0.5) * (y1 - y0) / ny;
          double pax, pay, pbx, pby;
          if (!maps[static_cast<size_t>(a)].ToImage(x, y, &pax, &pay) ||
              !maps[static_cast<size_t>(b)].ToImage(x, y, &pbx, &pby)) {
            continue;
          }
          Eigen::Vector3d va, vb;
          if (!ta.Sample(pax, pay, &va) || !tb.Sample(pbx, pby, &vb)) continue;
          if (va.minCoeff() < options.min_linear || vb.minCoeff() < options.min_linear ||
              va.maxCoeff() > options.max_linear || vb.maxCoeff() > options.max_linear) {
            continue;
          }
          OverlapPoint p;
          p.a = a;
          p.b = b;
          p.log_ratio = va.array().log() - vb.array().log();
          p.ra2 = NormalisedRadius2(ca, pax, pay);
          p.rb2 = NormalisedRadius2(cb, pbx, pby);
          per_slot[s].push_back(p);
        }
      }
    }
  });
  thumbs.clear();
  thumbs.shrink_to_fit();

  // The problem: one log-gain block per placed image, one flat-field block per camera.
  std::vector<std::array<double, 3>> log_gain(static_cast<size_t>(n), {0, 0, 0});
  std::vector<std::array<double, 3>> flat(cameras.size(), {0, 0, 0});
  std::vector<int> points_of_image(static_cast<size_t>(n), 0);
  std::vector<bool> camera_used(cameras.size(), false);
  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);
  double before = 0;
  int last_pair_a = -1, last_pair_b = -1;
  for (const auto& points : per_slot) {
    for (const OverlapPoint& p : points) {
      if (p.a != last_pair_a || p.b != last_pair_b) {
        ++summary.pairs;
        last_pair_a = p.a;
        last_pair_b = p.b;
      }
      ++summary.points;
      ++points_of_image[static_cast<size_t>(p.a)];
      ++points_of_image[static_cast<size_t>(p.b)];
      before += p.log_ratio.squaredNorm();
      const int cam_a = alignment.images[p.a].camera, cam_b = alignment.images[p.b].camera;
      camera_used[static_cast<size_t>(cam_a)] = camera_used[static_cast<size_t>(cam_b)] = true;
      auto* loss = new ceres::HuberLoss(options.loss_scale);
      if (cam_a == cam_b) {
        problem.AddResidualBlock(SameCameraRatioCost::Create(p.log_ratio, p.ra2, p.rb2), loss,
                                 log_gain[p.a].data(), log_gain[p.b].data(), flat[cam_a].data());
      } else {
        problem.AddResidualBlock(CrossCameraRatioCost::Create(p.log_ratio, p.ra2, p.rb2), loss,
                                 log_gain[p.a].data(), log_gain[p.b].data(), flat[cam_a].data(),
                                 flat[cam_b].data());
      }
    }
  }
  for (const Footprint& fp : fps) {
    if (points_of_image[static_cast<size_t>(fp.image)] == 0) ++summary.images_unconstrained;
  }
  if (summary.points > 0) {
    for (const Footprint& fp : fps) {
      double* g = log_gain[static_cast<size_t>(fp.image)].data();
      if (points_of_image[static_cast<size_t>(fp.image)] == 0) continue;
      problem.AddResidualBlock(ZeroPriorCost::Create(options.gain_prior_sigma), nullptr, g);
      if (!options.estimate_gains) problem.SetParameterBlockConstant(g);
    }
    for (size_t c = 0; c < cameras.size(); ++c) {
      if (!camera_used[c]) continue;
      problem.AddResidualBlock(ZeroPriorCost::Create(options.vignetting_prior_sigma), nullptr,
                               flat[c].data());
      if (!options.estimate_vignetting) problem.SetParameterBlockConstant(flat[c].data());
    }
    ceres::Solver::Options solver;
    solver.max_num_iterations = options.max_iterations;
    // One thread: the solve is small next to the render, and a fixed evaluation order makes
    // the model, and so the canvas, the same bits whatever the thread count.
    solver.num_threads = 1;
    solver.logging_type = ceres::SILENT;
    solver.minimizer_progress_to_stdout = false;
    const bool sparse = ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
                        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE);
    // Ceres's dense solvers hold the whole Jacobian as a dense matrix, residuals x unknowns:
    // on the demo survey (174k points x 3 channels, ~300 unknowns) that was 1.25 GB, the
    // render's peak memory. Each residual touches two images, so the sparse normal equations
    // are small; dense only where the dense Jacobian is small too.
    const double dense_bytes = 8.0 * problem.NumResiduals() * problem.NumParameters();
    solver.linear_solver_type = sparse && dense_bytes > 32.0 * (1 << 20)
                                    ? ceres::SPARSE_NORMAL_CHOLESKY
                                    : ceres::DENSE_NORMAL_CHOLESKY;
    ceres::Solver::Summary s;
    ceres::Solve(solver, &problem, &s);
    if (!s.IsSolutionUsable()) {
      return Status::Internal("photometric solve failed: " + s.BriefReport());
    }
    summary.iterations = static_cast<int>(s.iterations.size());
    double after = 0;
    for (const auto& points : per_slot) {
      for (const OverlapPoint& p : points) {
        const int cam_a = alignment.images[p.a].camera, cam_b = alignment.images[p.b].camera;
        const double v = photometric_internal::LogVignetting(flat[cam_a].data(), p.ra2) -
                         photometric_internal::LogVignetting(flat[cam_b].data(), p.rb2);
        for (int c = 0; c < 3; ++c) {
          const double r = p.log_ratio[c] - (log_gain[p.a][c] - log_gain[p.b][c]) - v;
          after += r * r;
        }
      }
    }
    summary.rms_before = std::sqrt(before / (3.0 * summary.points));
    summary.rms_after = std::sqrt(after / (3.0 * summary.points));
  }
  for (size_t c = 0; c < cameras.size(); ++c) {
    model.cameras[c].log_coeffs = {flat[c][0], flat[c][1], flat[c][2]};
  }
  for (int i = 0; i < n; ++i) {
    model.gains[static_cast<size_t>(i)] = Eigen::Vector3d(
        std::exp(log_gain[i][0]), std::exp(log_gain[i][1]), std::exp(log_gain[i][2]));
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary_out != nullptr) *summary_out = summary;
  return model;
}

InverseFalloffTable::InverseFalloffTable(const VignettingModel& model, const Camera& camera) {
  double r2_max = 0;
  for (double x : {-0.5, camera.width - 0.5}) {
    for (double y : {-0.5, camera.height - 0.5}) {
      r2_max = std::max(r2_max, NormalisedRadius2(camera, x, y));
    }
  }
  r2_max = std::max(r2_max, 1e-6) * 1.001;
  scale_ = kNodes / r2_max;
  values_.resize(kNodes + 1);
  for (int i = 0; i <= kNodes; ++i) {
    values_[static_cast<size_t>(i)] = static_cast<float>(1.0 / model.Attenuation(i / scale_));
  }
}

}  // namespace soffit
