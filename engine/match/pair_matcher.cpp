#include "engine/match/pair_matcher.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/LU>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "engine/check.h"
#include "engine/match/feature_extractor.h"
#include "engine/match/guided_ncc_search.h"
#include "engine/match/homography_fit.h"

namespace soffit {
namespace {

struct SiftStage {
  bool ok = false;
  Eigen::Matrix3d a_from_b = Eigen::Matrix3d::Identity();  // full-resolution pixels
  LevelStats stats;
  std::string why;  // when not ok
};

// Descriptor rows as float for OpenCV's L2 matcher.
cv::Mat DescriptorMatrix(const ImageFeatures& f) {
  cv::Mat bytes(static_cast<int>(f.descriptors.size()), kSiftDescriptorSize, CV_8U,
                const_cast<uint8_t*>(f.descriptors.empty() ? nullptr : f.descriptors[0].data()));
  cv::Mat floats;
  bytes.convertTo(floats, CV_32F);
  return floats;
}

SiftStage MatchSift(const ImagePyramid& a, const ImageFeatures& fa, const ImagePyramid& b,
                    const ImageFeatures& fb, const MatchOptions& o) {
  const int coarse = o.levels - 1;
  SiftStage s;
  s.stats.level = coarse;
  s.stats.scale = a.scale(coarse);
  s.stats.method = LevelMethod::kSift;
  std::vector<Eigen::Vector2d> in_b, in_a;
  if (fa.sift.size() >= 2 && !fb.sift.empty()) {
    cv::BFMatcher matcher(cv::NORM_L2);
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(DescriptorMatrix(fb), DescriptorMatrix(fa), knn, 2);
    for (const auto& m : knn) {
      if (m.size() < 2 || !(m[0].distance < o.ratio * m[1].distance)) continue;
      const SiftKeypoint& kb = fb.sift[m[0].queryIdx];
      const SiftKeypoint& ka = fa.sift[m[0].trainIdx];
      in_b.emplace_back(kb.x, kb.y);
      in_a.emplace_back(ka.x, ka.y);
    }
  }
  s.stats.tentative = static_cast<int>(in_b.size());
  const HomographyFit fit = FitHomographyRansac(in_b, in_a, o.ransac_threshold_px[coarse],
                                                o.ransac_max_iterations, o.ransac_confidence);
  if (fit.ok) {
    s.stats.inliers = static_cast<int>(fit.inliers.size());
    s.stats.rms_px = fit.rms_px;
  }
  std::ostringstream why;
  if (!fit.ok || s.stats.inliers < o.min_sift_inliers) {
    why << "SIFT found " << s.stats.inliers << " inliers of " << s.stats.tentative
        << " ratio-test matches (" << fa.sift.size() << " and " << fb.sift.size()
        << " keypoints; need " << o.min_sift_inliers << ")";
    s.why = why.str();
    return s;
  }
  s.a_from_b = a.full_from_level(coarse) * fit.dst_from_src * b.level_from_full(coarse);
  if (!IsPlausibleHomography(s.a_from_b, b.width(), b.height())) {
    s.why = "SIFT homography is implausible (folds, mirrors or rescales the frame)";
    return s;
  }
  s.stats.accepted = true;
  s.ok = true;
  return s;
}

// One pass of the guided levels from `first_level` down to full resolution.
struct GuidedRun {
  bool ok = false;
  std::string why;
  Eigen::Matrix3d a_from_b = Eigen::Matrix3d::Identity();
  std::vector<LevelStats> levels;
  int tentative = 0;  // full-resolution NCC matches
  double rms_px = 0;
  std::vector<PointPair> pairs;
};

GuidedRun RunGuided(const ImagePyramid& a, const ImageFeatures& fa, const ImagePyramid& b,
                    const ImageFeatures& fb, const MatchOptions& o, Eigen::Matrix3d a_from_b,
                    double uncertainty_px, int first_level) {
  GuidedRun run;
  for (int l = first_level; l >= 0; --l) {
    LevelStats st;
    st.level = l;
    st.scale = a.scale(l);
    st.method = LevelMethod::kGuided;
    st.search_radius = std::clamp(static_cast<int>(std::ceil(uncertainty_px / st.scale)) + 1,
                                  o.min_search_radius, o.max_search_radius);
    const Eigen::Matrix3d level_a_from_b = a.level_from_full(l) * a_from_b * b.full_from_level(l);
    GuidedSearchParams params;
    params.patch_size = o.ncc_patch_size;
    params.radius = st.search_radius;
    params.min_ncc = o.min_ncc;
    params.min_patch_contrast = o.min_patch_contrast;
    params.min_margin = o.min_ncc_margin;
    const GuidedSearchResult from_b =
        GuidedNccSearch(b.level(l), a.level(l), level_a_from_b, fb.corners[l], params);
    const GuidedSearchResult from_a =
        GuidedNccSearch(a.level(l), b.level(l), level_a_from_b.inverse(), fa.corners[l], params);

    std::vector<Eigen::Vector2d> in_b, in_a;
    std::vector<float> ncc;
    for (const GuidedMatch& m : from_b.matches) {
      in_b.push_back(m.point_in_src);
      in_a.push_back(m.point_in_dst);
      ncc.push_back(m.ncc);
    }
    for (const GuidedMatch& m : from_a.matches) {
      in_b.push_back(m.point_in_dst);
      in_a.push_back(m.point_in_src);
      ncc.push_back(m.ncc);
    }
    st.tentative = static_cast<int>(in_b.size());
    const HomographyFit fit = FitHomographyRansac(in_b, in_a, o.ransac_threshold_px[l],
                                                  o.ransac_max_iterations, o.ransac_confidence);
    if (fit.ok) {
      st.inliers = static_cast<int>(fit.inliers.size());
      st.rms_px = fit.rms_px;
    }
    const Eigen::Matrix3d candidate =
        a.full_from_level(l) * fit.dst_from_src * b.level_from_full(l);
    st.accepted = fit.ok && st.inliers >= o.min_inliers &&
                  IsPlausibleHomography(candidate, b.width(), b.height());
    run.levels.push_back(st);

    if (from_a.candidates == 0 && from_b.candidates == 0) {
      run.why = "no overlap: no corner of either image maps into the other";
      return run;
    }
    if (st.accepted) {
      a_from_b = candidate / candidate(2, 2);
      // A solved level is good to about its RANSAC threshold; twice that covers the error
      // extrapolated to the overlap's far edges.
      uncertainty_px = 2.0 * o.ransac_threshold_px[l] * st.scale;
    }
    if (l == 0) {
      if (!st.accepted) {
        std::ostringstream why;
        why << "full resolution: " << st.inliers << " inliers of " << st.tentative
            << " NCC matches (need " << o.min_inliers << ")";
        run.why = why.str();
        return run;
      }
      run.ok = true;
      run.a_from_b = a_from_b;
      run.tentative = st.tentative;
      run.rms_px = fit.rms_px;
      run.pairs.reserve(fit.inliers.size());
      for (int i : fit.inliers) run.pairs.push_back({in_a[i], in_b[i], ncc[i]});
    }
  }
  return run;
}

void CheckInputs(const ImagePyramid& p, const ImageFeatures& f, const MatchOptions& o,
                 const char* which) {
  SOFFIT_CHECK(p.levels() == o.levels, "image " << which << ": pyramid has " << p.levels()
                                                << " levels, options ask for " << o.levels);
  SOFFIT_CHECK(f.options_fingerprint == o.FeatureFingerprint() && f.levels == o.levels &&
                   static_cast<int>(f.corners.size()) == o.levels,
               "image " << which << ": features were extracted with other options");
  SOFFIT_CHECK(f.width == p.width() && f.height == p.height(),
               "image " << which << ": features are for a " << f.width << "x" << f.height
                        << " image, pyramid is " << p.width() << "x" << p.height());
  SOFFIT_CHECK(f.descriptors.size() == f.sift.size(),
               "image " << which << ": descriptor count mismatch");
}

}  // namespace

const char* MatchSeedName(MatchSeed seed) {
  switch (seed) {
    case MatchSeed::kSift:
      return "sift";
    case MatchSeed::kPredicted:
      return "predicted";
    case MatchSeed::kNone:
      break;
  }
  return "none";
}

PairMatcher::PairMatcher(const MatchOptions& options) : options_(options) {
  const Status s = options.Check();
  if (!s.ok()) throw StatusError(s);
}

PairMatch PairMatcher::Match(const ImagePyramid& a, const ImageFeatures& features_a,
                             const ImagePyramid& b, const ImageFeatures& features_b,
                             const std::optional<Eigen::Matrix3d>& predicted_a_from_b) const {
  const MatchOptions& o = options_;
  CheckInputs(a, features_a, o, "A");
  CheckInputs(b, features_b, o, "B");
  const int coarse = o.levels - 1;

  PairMatch out;
  out.options_fingerprint = o.MatchFingerprint();
  const SiftStage sift = MatchSift(a, features_a, b, features_b, o);
  std::string failures;
  // Seeds in order of trust: SIFT's homography, then the caller's prediction. A SIFT
  // homography that the guided levels cannot confirm (repetitive texture) falls back too.
  struct Seed {
    MatchSeed kind;
    Eigen::Matrix3d a_from_b;
    double uncertainty_px;
    int first_level;
  };
  std::vector<Seed> seeds;
  if (sift.ok) {
    seeds.push_back({MatchSeed::kSift, sift.a_from_b,
                     2.0 * o.ransac_threshold_px[coarse] * a.scale(coarse),
                     std::max(0, coarse - 1)});
  } else {
    failures = sift.why;
  }
  if (predicted_a_from_b) {
    SOFFIT_CHECK(predicted_a_from_b->allFinite() && std::abs((*predicted_a_from_b)(2, 2)) > 0,
                 "predicted homography is not finite");
    seeds.push_back({MatchSeed::kPredicted, *predicted_a_from_b / (*predicted_a_from_b)(2, 2),
                     o.predicted_uncertainty_px, coarse});
  }
  for (const Seed& seed : seeds) {
    GuidedRun run = RunGuided(a, features_a, b, features_b, o, seed.a_from_b, seed.uncertainty_px,
                              seed.first_level);
    out.levels.clear();
    out.levels.push_back(sift.stats);
    out.levels.insert(out.levels.end(), run.levels.begin(), run.levels.end());
    if (run.ok) {
      out.ok = true;
      out.seed = seed.kind;
      out.a_from_b = run.a_from_b;
      out.pairs = std::move(run.pairs);
      out.inliers = static_cast<int>(out.pairs.size());
      out.tentative = run.tentative;
      out.inlier_ratio = run.tentative > 0 ? double(out.inliers) / run.tentative : 0.0;
      out.rms_px = run.rms_px;
      return out;
    }
    if (!failures.empty()) failures += "; ";
    failures += std::string(MatchSeedName(seed.kind)) + " seed: " + run.why;
  }
  if (!predicted_a_from_b && !sift.ok) failures += ", and no predicted homography was given";
  if (out.levels.empty()) out.levels.push_back(sift.stats);
  out.failure = failures;
  return out;
}

PairMatch PairMatcher::Match(const GrayImageView& a, const GrayImageView& b,
                             const std::optional<Eigen::Matrix3d>& predicted_a_from_b) const {
  const FeatureExtractor extractor(options_);
  const ImagePyramid pa = ImagePyramid::Build(a, options_.levels, options_.downscale);
  const ImagePyramid pb = ImagePyramid::Build(b, options_.levels, options_.downscale);
  const ImageFeatures fa = extractor.Extract(pa);
  const ImageFeatures fb = extractor.Extract(pb);
  return Match(pa, fa, pb, fb, predicted_a_from_b);
}

}  // namespace soffit
