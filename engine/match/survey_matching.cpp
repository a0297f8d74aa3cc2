// MatchSurvey (survey_matching.h): undistort, build pyramids in a bounded LRU, reuse the
// store, match the planned pairs in parallel, and, without poses, find cross-strip pairs by a
// coarse pass over SIFT descriptors. PlanSurveyPairs lives in survey_pair_planner.cpp.
#include "engine/match/survey_matching.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <tbb/parallel_for.h>

#include "engine/check.h"
#include "engine/match/feature_extractor.h"
#include "engine/match/gray_image.h"
#include "engine/match/homography_fit.h"
#include "engine/match/image_pyramid.h"
#include "engine/match/pair_matcher.h"
#include "engine/match/survey_image_cache.h"
#include "io/canvas.h"

namespace soffit {
namespace {

uint64_t Fnv1a64(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (char c : s) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h;
}

}  // namespace

std::string SurveyImageKey(const SurveyImage& image, const Camera& camera) {
  std::string key = FileStoreKey(image.file);
  if (!NeedsUndistortion(camera)) return key;
  char model[320];
  std::snprintf(model, sizeof(model), "%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g",
                camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy, camera.k1,
                camera.k2, camera.p1, camera.p2);
  char suffix[40];
  std::snprintf(suffix, sizeof(suffix), "@undistorted-%016llx",
                static_cast<unsigned long long>(Fnv1a64(model)));
  return key + suffix;
}

namespace {

// Consecutive runs of `order` (pair indices) whose images fit the cache together.
std::vector<std::vector<int>> Chunks(const std::vector<int>& order,
                                     const std::vector<SurveyPair>& pairs, int capacity) {
  std::vector<std::vector<int>> chunks;
  std::set<int> images;
  for (int k : order) {
    const int extra = (images.count(pairs[k].a) ? 0 : 1) + (images.count(pairs[k].b) ? 0 : 1);
    if (!chunks.empty() && static_cast<int>(images.size()) + extra > capacity) images.clear();
    if (images.empty()) chunks.emplace_back();
    images.insert(pairs[k].a);
    images.insert(pairs[k].b);
    chunks.back().push_back(k);
  }
  return chunks;
}

std::vector<int> ChunkImages(const std::vector<int>& chunk, const std::vector<SurveyPair>& pairs) {
  std::set<int> images;
  for (int k : chunk) {
    images.insert(pairs[k].a);
    images.insert(pairs[k].b);
  }
  return {images.begin(), images.end()};
}

// Where each image sits along the sweep. Posed: its rough centre on the canvas projected on
// the footprints' principal axis, so the sweep crosses every strip at once and a cross pair's
// images are loaded together with their strips' along pairs. Unposed: capture order.
std::vector<double> SweepPositions(const Survey& survey) {
  const int n = static_cast<int>(survey.images.size());
  std::vector<double> position(n, 0.0);
  if (!survey.has_poses()) {
    std::vector<int> order(n);
    for (int i = 0; i < n; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int x, int y) {
      const SurveyImage &a = survey.images[x], &b = survey.images[y];
      return std::tie(a.strip, a.order, a.camera, x) < std::tie(b.strip, b.order, b.camera, y);
    });
    for (int k = 0; k < n; ++k) position[order[k]] = k;
    return position;
  }
  const CanvasGeometry canvas = CanvasGeometry::ForSurvey(survey);
  std::vector<Eigen::Vector2d> centre(n, Eigen::Vector2d::Zero());
  std::vector<char> valid(n, 0);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int count = 0;
  for (int i = 0; i < n; ++i) {
    const SurveyImage& im = survey.images[i];
    const Camera& cam = survey.cameras[im.camera];
    if (cam.fx <= 0 || cam.fy <= 0) continue;
    const Eigen::Vector2d c =
        ApplyHomography(CanvasFromImage(cam, im.rough_pose->world_from_rig, canvas),
                        Eigen::Vector2d(0.5 * (cam.width - 1), 0.5 * (cam.height - 1)));
    if (!c.allFinite()) continue;
    centre[i] = c;
    valid[i] = 1;
    mean += c;
    ++count;
  }
  if (count == 0) return position;
  mean /= count;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int i = 0; i < n; ++i) {
    if (valid[i]) cov += (centre[i] - mean) * (centre[i] - mean).transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);  // largest eigenvalue
  // An image without a usable centre has no pairs (the planner finds no footprint for it).
  for (int i = 0; i < n; ++i) position[i] = valid[i] ? (centre[i] - mean).dot(axis) : 0.0;
  return position;
}

// ---------------------------------------------------------------------------------------------
// Subsampling

// Keeps at most `max_points` of the pairs, spread over the overlap: a grid of at most
// `max_points` cells over the points' extent in A, the best NCC of every cell first, then
// every cell's second best, and so on. The result keeps the matcher's order.
void Subsample(std::vector<PointPair>* pairs, int max_points) {
  if (max_points <= 0 || static_cast<int>(pairs->size()) <= max_points) return;
  Eigen::AlignedBox2d box;
  for (const PointPair& p : *pairs) box.extend(p.point_in_a);
  const Eigen::Vector2d size = box.sizes().cwiseMax(1.0);
  const int gx = std::max(1, static_cast<int>(std::sqrt(max_points * size.x() / size.y())));
  const int gy = std::max(1, max_points / gx);
  const int n = static_cast<int>(pairs->size());
  std::vector<int> cell(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d t = ((*pairs)[i].point_in_a - box.min()).cwiseQuotient(size);
    const int cx = std::clamp(static_cast<int>(t.x() * gx), 0, gx - 1);
    const int cy = std::clamp(static_cast<int>(t.y() * gy), 0, gy - 1);
    cell[i] = cy * gx + cx;
  }
  std::vector<int> by_cell(n);
  for (int i = 0; i < n; ++i) by_cell[i] = i;
  std::sort(by_cell.begin(), by_cell.end(), [&](int x, int y) {
    return std::tuple(cell[x], -(*pairs)[x].ncc, x) < std::tuple(cell[y], -(*pairs)[y].ncc, y);
  });
  std::vector<int> rank(n);
  for (int k = 0; k < n; ++k) {
    rank[by_cell[k]] =
        k > 0 && cell[by_cell[k]] == cell[by_cell[k - 1]] ? rank[by_cell[k - 1]] + 1 : 0;
  }
  std::sort(by_cell.begin(), by_cell.end(), [&](int x, int y) {
    return std::tuple(rank[x], -(*pairs)[x].ncc, x) < std::tuple(rank[y], -(*pairs)[y].ncc, y);
  });
  by_cell.resize(max_points);
  std::sort(by_cell.begin(), by_cell.end());
  std::vector<PointPair> kept;
  kept.reserve(max_points);
  for (int i : by_cell) kept.push_back((*pairs)[i]);
  *pairs = std::move(kept);
}

// ---------------------------------------------------------------------------------------------
// The run

// The coarse pass's view of one image: a prefix of its SIFT keypoints.
struct CoarseImage {
  cv::Mat descriptors;                  // CV_8U, one row per keypoint
  std::vector<Eigen::Vector2d> points;  // coarsest-level pixels
  Eigen::Matrix3d full_from_coarse = Eigen::Matrix3d::Identity();
};

// One scored candidate of the coarse pass: RANSAC inliers of i's descriptors against j's.
struct CoarseHit {
  int i = 0;
  int j = 0;
  int score = 0;
  Eigen::Matrix3d j_from_i = Eigen::Matrix3d::Identity();  // full-resolution pixels
};

class SurveyMatcher {
 public:
  SurveyMatcher(const Survey& survey, const SurveyMatchOptions& options, const FeatureStore& store,
                Progress* progress)
      : survey_(survey),
        o_(options),
        store_(store),
        progress_(progress),
        extractor_(options.match),
        matcher_(options.match),
        cache_(options.max_pyramids, [this](int i) { return Load(i); }),
        keys_(survey.images.size()),
        undistorters_(survey.cameras.size()) {}

  // `explicit_pairs`: match these instead of the planned ones (and no coarse pass), and do
  // not take a stored failure as the answer (the caller has a better prediction).
  Result<SurveyMatches> Run(const std::vector<SurveyPair>* explicit_pairs = nullptr);

 private:
  std::unique_ptr<const LoadedImage> Load(int image) const;
  ImageFeatures FeaturesFor(int image, const ImagePyramid& pyramid) const;
  std::vector<SurveyPair> CoarseCrossPairs();
  std::vector<CoarseImage> LoadCoarse(const std::vector<int>& members);
  CoarseImage CoarseOf(const ImageFeatures& f) const;
  std::optional<CoarseHit> Score(const cv::Mat& query, const CoarseImage& q,
                                 const CoarseImage& t) const;
  void Advance() {
    if (progress_ != nullptr) progress_->Advance();
  }

  const Survey& survey_;
  const SurveyMatchOptions& o_;
  const FeatureStore& store_;
  Progress* progress_;
  FeatureExtractor extractor_;
  PairMatcher matcher_;
  SurveyImageCache cache_;
  std::vector<std::string> keys_;                           // per image, for the images needed
  std::vector<std::unique_ptr<Undistorter>> undistorters_;  // per camera; null: none needed
};

std::unique_ptr<const LoadedImage> SurveyMatcher::Load(int index) const {
  const SurveyImage& image = survey_.images[index];
  const Camera& camera = survey_.cameras[image.camera];
  Result<GrayImage> recorded = GrayImage::Read(image.file);
  if (!recorded.ok()) throw StatusError(recorded.status());
  if (camera.width > 0 &&
      (recorded->width() != camera.width || recorded->height() != camera.height)) {
    throw StatusError(Status::Invalid(
        image.file.string() + ": image is " + std::to_string(recorded->width()) + "x" +
        std::to_string(recorded->height()) + ", camera \"" + camera.id + "\" is " +
        std::to_string(camera.width) + "x" + std::to_string(camera.height)));
  }
  auto out = std::make_unique<LoadedImage>();
  const Undistorter* undistorter = undistorters_[image.camera].get();
  if (undistorter != nullptr) {
    const GrayImage undistorted = undistorter->Apply(*recorded);
    out->pyramid = ImagePyramid::Build(undistorted.view(), o_.match.levels, o_.match.downscale);
  } else {
    out->pyramid = ImagePyramid::Build(recorded->view(), o_.match.levels, o_.match.downscale);
  }
  out->features = FeaturesFor(index, out->pyramid);
  return out;
}

ImageFeatures SurveyMatcher::FeaturesFor(int image, const ImagePyramid& pyramid) const {
  Result<ImageFeatures> stored = store_.GetFeatures(keys_[image], o_.match.FeatureFingerprint());
  if (stored.ok() && stored->width == pyramid.width() && stored->height == pyramid.height()) {
    return std::move(stored).value();
  }
  // Missing, stale or corrupt: recompute and overwrite.
  ImageFeatures features = extractor_.Extract(pyramid);
  const Status put = store_.PutFeatures(keys_[image], features);
  if (!put.ok()) throw StatusError(put);
  return features;
}

CoarseImage SurveyMatcher::CoarseOf(const ImageFeatures& f) const {
  CoarseImage c;
  const int n = std::min(static_cast<int>(f.sift.size()), o_.coarse_max_features);
  c.descriptors.create(n, kSiftDescriptorSize, CV_8U);
  for (int k = 0; k < n; ++k) {
    std::copy(f.descriptors[k].begin(), f.descriptors[k].end(), c.descriptors.ptr<uint8_t>(k));
    c.points.emplace_back(f.sift[k].x, f.sift[k].y);
  }
  // The coarsest level's size by ImagePyramid::Build's rule, for its full_from_level (the
  // stored features carry no pyramid).
  int w = f.width, h = f.height;
  for (int l = 1; l < f.levels; ++l) {
    w = std::max(1, static_cast<int>(std::lround(w / f.downscale)));
    h = std::max(1, static_cast<int>(std::lround(h / f.downscale)));
  }
  const double sx = static_cast<double>(f.width) / w, sy = static_cast<double>(f.height) / h;
  c.full_from_coarse << sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1;
  return c;
}

std::vector<CoarseImage> SurveyMatcher::LoadCoarse(const std::vector<int>& members) {
  std::vector<CoarseImage> out(members.size());
  std::vector<char> found(members.size(), 0);
  const uint64_t fingerprint = o_.match.FeatureFingerprint();
  tbb::parallel_for(size_t{0}, members.size(), [&](size_t k) {
    const Camera& camera = survey_.cameras[survey_.images[members[k]].camera];
    Result<ImageFeatures> f = store_.GetFeatures(keys_[members[k]], fingerprint);
    if (f.ok() && (camera.width <= 0 || (f->width == camera.width && f->height == camera.height))) {
      out[k] = CoarseOf(*f);
      found[k] = 1;
    }
  });
  // The rest are analysed through the cache, a cacheful at a time; the last ones stay there
  // for the pairs that follow.
  std::vector<size_t> missing;
  for (size_t k = 0; k < members.size(); ++k) {
    if (!found[k]) missing.push_back(k);
  }
  for (size_t start = 0; start < missing.size(); start += cache_.capacity()) {
    const size_t end = std::min(missing.size(), start + cache_.capacity());
    std::vector<int> chunk;
    for (size_t m = start; m < end; ++m) chunk.push_back(members[missing[m]]);
    cache_.Prepare(chunk);
    for (size_t m = start; m < end; ++m) {
      out[missing[m]] = CoarseOf(cache_.at(members[missing[m]]).features);
    }
  }
  return out;
}

std::optional<CoarseHit> SurveyMatcher::Score(const cv::Mat& query, const CoarseImage& q,
                                              const CoarseImage& t) const {
  if (q.descriptors.rows < 4 || t.descriptors.rows < 2) return std::nullopt;
  cv::Mat train;
  t.descriptors.convertTo(train, CV_32F);
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_L2).knnMatch(query, train, knn, 2);
  std::vector<Eigen::Vector2d> in_q, in_t;
  for (const auto& m : knn) {
    if (m.size() < 2 || !(m[0].distance < o_.match.ratio * m[1].distance)) continue;
    in_q.push_back(q.points[m[0].queryIdx]);
    in_t.push_back(t.points[m[0].trainIdx]);
  }
  if (static_cast<int>(in_q.size()) < std::max(4, o_.coarse_min_matches)) return std::nullopt;
  const int coarse = o_.match.levels - 1;
  const HomographyFit fit =
      FitHomographyRansac(in_q, in_t, o_.match.ransac_threshold_px[coarse],
                          o_.match.ransac_max_iterations, o_.match.ransac_confidence);
  if (!fit.ok || static_cast<int>(fit.inliers.size()) < o_.coarse_min_matches) return std::nullopt;
  CoarseHit hit;
  hit.score = static_cast<int>(fit.inliers.size());
  hit.j_from_i = t.full_from_coarse * fit.dst_from_src * q.full_from_coarse.inverse();
  return hit;
}

std::vector<SurveyPair> SurveyMatcher::CoarseCrossPairs() {
  const int n = static_cast<int>(survey_.images.size());
  std::map<int, std::vector<int>> members;  // strip -> images in capture order
  for (int i = 0; i < n; ++i) members[survey_.images[i].strip].push_back(i);
  for (auto& [strip, list] : members) {
    std::sort(list.begin(), list.end(), [&](int x, int y) {
      const SurveyImage &a = survey_.images[x], &b = survey_.images[y];
      return std::tie(a.order, a.camera, x) < std::tie(b.order, b.camera, y);
    });
  }
  std::vector<CoarseHit> hits;
  std::map<int, std::vector<CoarseImage>> coarse;  // two strips at a time
  for (const auto& [strip, list] : members) {
    if (!members.count(strip + 1)) continue;
    for (auto it = coarse.begin(); it != coarse.end();) {
      it = it->first < strip ? coarse.erase(it) : std::next(it);
    }
    if (!coarse.count(strip)) coarse[strip] = LoadCoarse(list);
    const std::vector<int>& next = members.at(strip + 1);
    if (!coarse.count(strip + 1)) coarse[strip + 1] = LoadCoarse(next);
    const std::vector<CoarseImage>& here = coarse.at(strip);
    const std::vector<CoarseImage>& there = coarse.at(strip + 1);
    std::vector<std::vector<CoarseHit>> found(list.size());
    tbb::parallel_for(size_t{0}, list.size(), [&](size_t x) {
      cv::Mat query;
      here[x].descriptors.convertTo(query, CV_32F);
      for (size_t y = 0; y < next.size(); ++y) {
        std::optional<CoarseHit> hit = Score(query, here[x], there[y]);
        if (!hit) continue;
        hit->i = list[x];
        hit->j = next[y];
        found[x].push_back(*hit);
      }
    });
    for (const std::vector<CoarseHit>& f : found) hits.insert(hits.end(), f.begin(), f.end());
  }
  // Every image ranks its hits in each neighbouring strip (a hit counts for both its images).
  std::vector<std::vector<int>> of_image(n);
  for (size_t h = 0; h < hits.size(); ++h) {
    of_image[hits[h].i].push_back(static_cast<int>(h));
    of_image[hits[h].j].push_back(static_cast<int>(h));
  }
  std::set<int> chosen;
  for (int i = 0; i < n; ++i) {
    for (const int side : {-1, 1}) {
      std::vector<std::pair<int, int>> ranked;  // (-score, hit): best first, then capture order
      for (int h : of_image[i]) {
        const int partner = hits[h].i == i ? hits[h].j : hits[h].i;
        if (survey_.images[partner].strip == survey_.images[i].strip + side) {
          ranked.emplace_back(-hits[h].score, h);
        }
      }
      std::sort(ranked.begin(), ranked.end());
      const size_t keep = std::min(ranked.size(), size_t(o_.coarse_cross_candidates));
      for (size_t k = 0; k < keep; ++k) chosen.insert(ranked[k].second);
    }
  }
  std::vector<SurveyPair> pairs;
  for (int h : chosen) {
    const CoarseHit& hit = hits[h];
    SurveyPair p;
    p.a = std::min(hit.i, hit.j);
    p.b = std::max(hit.i, hit.j);
    p.kind = PairKind::kCross;
    if (o_.coarse_seed) {
      // The pass's homography is a seed the guided levels confirm or reject at full
      // resolution; a pair the matcher's own SIFT stage trusts never uses it.
      Eigen::Matrix3d a_from_b = hit.i == p.a ? hit.j_from_i.inverse() : hit.j_from_i;
      p.predicted_a_from_b = a_from_b / a_from_b(2, 2);
    }
    pairs.push_back(std::move(p));
  }
  return pairs;
}

Result<SurveyMatches> SurveyMatcher::Run(const std::vector<SurveyPair>* explicit_pairs) {
  std::vector<SurveyPair> pairs =
      explicit_pairs != nullptr ? *explicit_pairs : PlanSurveyPairs(survey_, o_.plan);
  const int n = static_cast<int>(survey_.images.size());
  for (const SurveyPair& p : pairs) {
    if (p.a < 0 || p.b < 0 || p.a >= n || p.b >= n || p.a == p.b) {
      return Status::Invalid("pair " + std::to_string(p.a) + "-" + std::to_string(p.b) +
                             ": not two images of the survey");
    }
  }
  const bool coarse_pass = explicit_pairs == nullptr && !survey_.has_poses() && o_.plan.cross &&
                           o_.coarse_cross_candidates > 0;
  std::vector<char> needed(n, coarse_pass ? 1 : 0);
  for (const SurveyPair& p : pairs) needed[p.a] = needed[p.b] = 1;
  // A missing file fails the run now, not after hours of matching the files before it.
  for (int i = 0; i < n; ++i) {
    std::error_code ec;
    if (needed[i] && !std::filesystem::is_regular_file(survey_.images[i].file, ec)) {
      return Status::NotFound(survey_.images[i].file.string() + ": no such file");
    }
  }
  tbb::parallel_for(0, n, [&](int i) {
    const SurveyImage& image = survey_.images[i];
    if (needed[i]) keys_[i] = SurveyImageKey(image, survey_.cameras[image.camera]);
  });
  std::vector<char> camera_used(survey_.cameras.size(), 0);
  for (int i = 0; i < n; ++i) {
    if (needed[i]) camera_used[survey_.images[i].camera] = 1;
  }
  for (size_t c = 0; c < survey_.cameras.size(); ++c) {
    if (camera_used[c] && NeedsUndistortion(survey_.cameras[c])) {
      undistorters_[c] = std::make_unique<Undistorter>(survey_.cameras[c]);
    }
  }

  if (coarse_pass) {
    std::vector<SurveyPair> cross = CoarseCrossPairs();
    pairs.insert(pairs.end(), cross.begin(), cross.end());
    std::sort(pairs.begin(), pairs.end(), [](const SurveyPair& x, const SurveyPair& y) {
      return std::pair(x.a, x.b) < std::pair(y.a, y.b);
    });
  }

  SurveyMatches out;
  const int count = static_cast<int>(pairs.size());
  out.matches.resize(count);
  for (int k = 0; k < count; ++k) out.matches[k].pair = pairs[k];
  if (progress_ != nullptr) progress_->SetTotal(count);

  const uint64_t fingerprint = o_.match.MatchFingerprint();
  std::vector<char> done(count, 0);
  tbb::parallel_for(0, count, [&](int k) {
    Result<PairMatch> stored = store_.GetMatch(keys_[pairs[k].a], keys_[pairs[k].b], fingerprint);
    if (!stored.ok()) return;  // missing, stale or corrupt: matched below and overwritten
    if (explicit_pairs != nullptr && !stored->ok) return;  // retried with the new prediction
    out.matches[k].match = std::move(stored).value();
    Subsample(&out.matches[k].match.pairs, o_.max_points_per_pair);
    done[k] = 1;
    Advance();
  });
  out.reused = static_cast<int>(std::count(done.begin(), done.end(), 1));

  const std::vector<double> position = SweepPositions(survey_);
  std::vector<int> pending;
  for (int k = 0; k < count; ++k) {
    if (!done[k]) pending.push_back(k);
  }
  auto sweep_key = [&](int k) {
    const double pa = position[pairs[k].a], pb = position[pairs[k].b];
    return std::tuple(std::max(pa, pb), std::min(pa, pb), pairs[k].a, pairs[k].b);
  };
  std::sort(pending.begin(), pending.end(),
            [&](int x, int y) { return sweep_key(x) < sweep_key(y); });
  for (const std::vector<int>& chunk : Chunks(pending, pairs, cache_.capacity())) {
    cache_.Prepare(ChunkImages(chunk, pairs));
    tbb::parallel_for(size_t{0}, chunk.size(), [&](size_t c) {
      const int k = chunk[c];
      const SurveyPair& p = pairs[k];
      const LoadedImage& a = cache_.at(p.a);
      const LoadedImage& b = cache_.at(p.b);
      const PairMatch fresh =
          matcher_.Match(a.pyramid, a.features, b.pyramid, b.features, p.predicted_a_from_b);
      // The run goes on with what the store now holds (its points are f32), not the f64
      // result, so a rerun that reads the store solves on the very same numbers. Otherwise
      // a pose-less run's estimated lens differed from a rerun's in the seventh digit, its
      // lens-keyed rematch missed the store, and the rerun ended elsewhere: 0.35 px against
      // 0.62 px median on the demo survey's folder form.
      Result<PairMatch> as_stored = store_.PutMatch(keys_[p.a], keys_[p.b], fresh);
      if (!as_stored.ok()) throw StatusError(as_stored.status());
      PairMatch m = std::move(as_stored).value();
      Subsample(&m.pairs, o_.max_points_per_pair);
      out.matches[k].match = std::move(m);
      Advance();
    });
  }
  for (const SurveyMatch& m : out.matches) out.failed += m.match.ok ? 0 : 1;
  out.images_loaded = cache_.loads();
  out.peak_pyramids = cache_.peak();
  return out;
}

}  // namespace

Status SurveyMatchOptions::Check() const {
  SOFFIT_RETURN_IF_ERROR(match.Check());
  SOFFIT_RETURN_IF_ERROR(plan.Check());
  auto bad = [](const char* field, const char* rule, int value) {
    return Status::Invalid(std::string("SurveyMatchOptions.") + field + ": must be " + rule +
                           ", got " + std::to_string(value));
  };
  if (max_pyramids < 2) return bad("max_pyramids", ">= 2", max_pyramids);
  if (max_points_per_pair < 0) return bad("max_points_per_pair", ">= 0", max_points_per_pair);
  if (coarse_cross_candidates < 0) {
    return bad("coarse_cross_candidates", ">= 0", coarse_cross_candidates);
  }
  if (coarse_max_features < 4) return bad("coarse_max_features", ">= 4", coarse_max_features);
  if (coarse_min_matches < 4) return bad("coarse_min_matches", ">= 4", coarse_min_matches);
  return Status::Ok();
}

Result<SurveyMatches> MatchSurvey(const Survey& survey, const SurveyMatchOptions& options,
                                  const FeatureStore& store, Progress* progress) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  try {
    SurveyMatcher matcher(survey, options, store, progress);
    return matcher.Run();
  } catch (const StatusError& e) {
    return e.status();
  } catch (const cv::Exception& e) {
    return Status::Internal(std::string("OpenCV failed while matching the survey: ") + e.what());
  }
}

Result<SurveyMatches> MatchSurveyPairs(const Survey& survey, const SurveyMatchOptions& options,
                                       const FeatureStore& store,
                                       const std::vector<SurveyPair>& pairs,
                                       Progress* progress) {
  SOFFIT_RETURN_IF_ERROR(options.Check());
  try {
    SurveyMatcher matcher(survey, options, store, progress);
    return matcher.Run(&pairs);
  } catch (const StatusError& e) {
    return e.status();
  } catch (const cv::Exception& e) {
    return Status::Internal(std::string("OpenCV failed while matching the survey: ") + e.what());
  }
}

}  // namespace soffit
