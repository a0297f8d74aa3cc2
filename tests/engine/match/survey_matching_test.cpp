// Survey matching against the synthetic survey's truth: the planner finds every truly
// overlapping pair without going quadratic, the driver's homographies and point pairs agree
// with the true canvas_from_image homographies (undistorted pixels), a rerun reuses the
// store, the result does not depend on the cache size, the folder form finds cross-strip
// pairs by its coarse pass, and a missing or corrupt image is an error naming it.
#include "engine/match/survey_matching.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/LU>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io/survey_json.h"
#include "tests/engine/match/concrete_texture.h"
#include "tools/synth/synth_generator.h"
#include "tools/synth/synth_layout.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

using ::testing::HasSubstr;
using testing::RmsOverOverlap;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The fraction of the smaller of two frames that the other covers, from their true
// canvas_from_image homographies: a lattice of points over each undistorted frame, mapped
// into the other. Independent of the planner's polygon code on purpose.
double TrueOverlap(const Eigen::Matrix3d& canvas_from_a, const Eigen::Matrix3d& canvas_from_b,
                   int width, int height) {
  auto covered = [&](const Eigen::Matrix3d& to_from) {
    constexpr int kSteps = 24;
    int inside = 0;
    for (int y = 0; y < kSteps; ++y) {
      for (int x = 0; x < kSteps; ++x) {
        const Eigen::Vector2d p((x + 0.5) * (width - 1) / kSteps,
                                (y + 0.5) * (height - 1) / kSteps);
        const Eigen::Vector2d q = (to_from * p.homogeneous()).hnormalized();
        inside += q.x() >= 0 && q.y() >= 0 && q.x() <= width - 1 && q.y() <= height - 1;
      }
    }
    return static_cast<double>(inside) / (kSteps * kSteps);
  };
  return std::max(covered(canvas_from_a.inverse() * canvas_from_b),
                  covered(canvas_from_b.inverse() * canvas_from_a));
}

// Canvas bounding box of a frame under a homography.
Eigen::AlignedBox2d CanvasBox(const Eigen::Matrix3d& canvas_from_image, int width, int height) {
  Eigen::AlignedBox2d box;
  for (const Eigen::Vector2d& c :
       {Eigen::Vector2d(0, 0), Eigen::Vector2d(width - 1, 0),
        Eigen::Vector2d(width - 1, height - 1), Eigen::Vector2d(0, height - 1)}) {
    box.extend((canvas_from_image * c.homogeneous()).hnormalized());
  }
  return box;
}

// A survey of `layout` without pixels: the planner needs only cameras, poses and the plane.
Survey SurveyOf(const SynthLayout& layout) {
  Survey s;
  s.name = "layout";
  s.cameras = layout.cameras();
  for (const SynthImage& im : layout.images()) {
    const SynthInstant& in = layout.instants()[im.instant];
    SurveyImage si;
    si.path = im.path;
    si.file = im.path;
    si.camera = im.camera;
    si.strip = in.strip;
    si.order = in.order;
    si.rough_pose = in.rough;
    s.images.push_back(si);
  }
  s.planes = {layout.plane()};
  s.output.gsd_mm = layout.params().gsd_mm;
  return s;
}

// Checks a plan against the truth: every pair of strips at most one apart whose true
// footprints overlap by >= `min_true_overlap` and that the capture structure allows is
// planned; no planned pair spans more than one strip. Returns the truly overlapping count.
int ExpectPlanCoversTruth(const Survey& survey, const std::vector<Eigen::Matrix3d>& truth,
                          const std::vector<SurveyPair>& plan, double min_true_overlap) {
  const int n = static_cast<int>(survey.images.size());
  std::set<std::pair<int, int>> planned;
  for (const SurveyPair& p : plan) {
    EXPECT_LT(p.a, p.b);
    EXPECT_LE(std::abs(survey.images[p.a].strip - survey.images[p.b].strip), 1)
        << survey.images[p.a].path << " - " << survey.images[p.b].path;
    EXPECT_TRUE(planned.emplace(p.a, p.b).second) << "pair " << p.a << "-" << p.b << " twice";
  }
  EXPECT_TRUE(
      std::is_sorted(plan.begin(), plan.end(), [](const SurveyPair& x, const SurveyPair& y) {
        return std::pair(x.a, x.b) < std::pair(y.a, y.b);
      }));
  std::vector<Eigen::AlignedBox2d> box(n);
  for (int i = 0; i < n; ++i) {
    const Camera& c = survey.cameras[survey.images[i].camera];
    box[i] = CanvasBox(truth[i], c.width, c.height);
  }
  int overlapping = 0, missed = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (!box[i].intersects(box[j])) continue;
      const SurveyImage &a = survey.images[i], &b = survey.images[j];
      if (a.strip == b.strip && a.order == b.order && a.camera == b.camera) continue;
      const Camera& c = survey.cameras[a.camera];
      const double overlap = TrueOverlap(truth[i], truth[j], c.width, c.height);
      if (overlap < min_true_overlap) continue;
      ++overlapping;
      if (!planned.count({i, j}) && ++missed <= 10) {
        ADD_FAILURE() << "not planned: " << a.path << " - " << b.path << ", true overlap "
                      << overlap;
      }
    }
  }
  EXPECT_EQ(missed, 0);
  return overlapping;
}

class SurveyMatchingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::path(::testing::TempDir()) /
                                     "soffit_survey_matching_test");
    std::filesystem::remove_all(*dir_);
    Result<SynthParams> params = SynthPreset("tiny");
    ASSERT_TRUE(params.ok());
    SynthOptions synth;
    synth.progress = false;
    const Result<SynthSummary> summary = GenerateSynthSurvey(*params, *dir_ / "survey", synth);
    ASSERT_TRUE(summary.ok()) << summary.status().message();
    Result<Survey> survey = LoadSurvey(*dir_ / "survey" / "survey.json");
    ASSERT_TRUE(survey.ok()) << survey.status().message();
    survey_ = new Survey(std::move(survey).value());
    Result<SynthTruth> truth = LoadSynthTruth(*dir_ / "survey");
    ASSERT_TRUE(truth.ok()) << truth.status().message();
    truth_ = new std::vector<Eigen::Matrix3d>();
    for (const SynthImageTruth& t : truth->images) truth_->push_back(t.canvas_from_image);
    ASSERT_EQ(truth_->size(), survey_->images.size());

    // The first run, which the tests below examine: posed, a fresh store.
    store_ = new FeatureStore(*dir_ / "store");
    const auto start = std::chrono::steady_clock::now();
    Result<SurveyMatches> first = MatchSurvey(*survey_, Options(), *store_, nullptr);
    first_seconds_ = Seconds(start);
    ASSERT_TRUE(first.ok()) << first.status().message();
    first_ = new SurveyMatches(std::move(first).value());
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    delete survey_;
    delete truth_;
    delete store_;
    delete first_;
  }

  static SurveyMatchOptions Options() {
    SurveyMatchOptions o;
    o.max_points_per_pair = 100;
    return o;
  }
  static Eigen::Matrix3d TrueAFromB(int a, int b) {
    const Eigen::Matrix3d h = (*truth_)[a].inverse() * (*truth_)[b];
    return h / h(2, 2);
  }
  static double TrueOverlapOf(int a, int b) {
    const Camera& c = survey_->cameras[survey_->images[a].camera];
    return TrueOverlap((*truth_)[a], (*truth_)[b], c.width, c.height);
  }
  // RMS over the overlap of a match's homography against the truth, undistorted pixels.
  static double RmsVsTruth(const SurveyMatch& m) {
    const Camera& c = survey_->cameras[survey_->images[m.pair.b].camera];
    return RmsOverOverlap(m.match.a_from_b, TrueAFromB(m.pair.a, m.pair.b), c.width, c.height,
                          c.width, c.height);
  }
  // A fresh store with the first run's features but none of its matches, so a run matches
  // every pair again without repeating the feature extraction.
  static void CopyFeatures(const FeatureStore& to) {
    std::filesystem::create_directories(to.root());
    std::filesystem::copy(store_->root() / "features", to.root() / "features",
                          std::filesystem::copy_options::recursive);
  }
  static std::string Name(const SurveyPair& p) {
    return survey_->images[p.a].path + " - " + survey_->images[p.b].path + " (" +
           PairKindName(p.kind) + ")";
  }

  static std::filesystem::path* dir_;
  static Survey* survey_;
  static std::vector<Eigen::Matrix3d>* truth_;
  static FeatureStore* store_;
  static SurveyMatches* first_;
  static double first_seconds_;
};
std::filesystem::path* SurveyMatchingTest::dir_ = nullptr;
Survey* SurveyMatchingTest::survey_ = nullptr;
std::vector<Eigen::Matrix3d>* SurveyMatchingTest::truth_ = nullptr;
FeatureStore* SurveyMatchingTest::store_ = nullptr;
SurveyMatches* SurveyMatchingTest::first_ = nullptr;
double SurveyMatchingTest::first_seconds_ = 0;

TEST_F(SurveyMatchingTest, PlanOfTheTinySurveyCoversEveryTrulyOverlappingPair) {
  // The tiny survey repeats one instant (a near-duplicate), which shifts the orders after it
  // by one: with it, two frames 2 steps apart are 3 instants apart and still overlap ~40%.
  PairPlanOptions o;
  o.along_neighbours = 3;
  const std::vector<SurveyPair> plan = PlanSurveyPairs(*survey_, o);
  const int overlapping = ExpectPlanCoversTruth(*survey_, *truth_, plan, 0.15);
  std::map<PairKind, int> kinds;
  std::vector<double> prediction_rms;
  int closer_than_inverse = 0;
  for (const SurveyPair& p : plan) {
    ++kinds[p.kind];
    EXPECT_GE(p.predicted_overlap, 0);
    EXPECT_LE(p.predicted_overlap, 1);
    // The prediction is the rough poses' B -> A homography: off by their error (tens of
    // pixels here), where the wrong direction or composition would be off by a frame step.
    ASSERT_TRUE(p.predicted_a_from_b.has_value());
    if (TrueOverlapOf(p.a, p.b) < 0.15) continue;
    const Camera& c = survey_->cameras[survey_->images[p.b].camera];
    const Eigen::Matrix3d truth = TrueAFromB(p.a, p.b);
    const double rms =
        RmsOverOverlap(*p.predicted_a_from_b, truth, c.width, c.height, c.width, c.height);
    const Eigen::Matrix3d inverse = p.predicted_a_from_b->inverse();
    const double inverse_rms =
        RmsOverOverlap(inverse / inverse(2, 2), truth, c.width, c.height, c.width, c.height);
    prediction_rms.push_back(rms);
    closer_than_inverse += rms < inverse_rms;
  }
  ASSERT_FALSE(prediction_rms.empty());
  std::sort(prediction_rms.begin(), prediction_rms.end());
  const double median = prediction_rms[prediction_rms.size() / 2];
  // The rough poses are 4 cm (80 px) off along the strip, one sigma: a pair's prediction
  // is off by about that, its inverse (the wrong direction) by twice the frames' offset.
  EXPECT_LT(median, 120);
  EXPECT_GE(closer_than_inverse, 0.9 * prediction_rms.size());
  std::printf(
      "  tiny: %zu images, %zu pairs planned (%d along, %d rig, %d cross), %d truly "
      "overlap >= 15%%\n",
      survey_->images.size(), plan.size(), kinds[PairKind::kAlong], kinds[PairKind::kRig],
      kinds[PairKind::kCross], overlapping);
  std::printf(
      "  rough-pose predictions vs the truth: median %.1f px, worst %.1f px RMS; %d of "
      "%zu closer than their inverse\n",
      median, prediction_rms.back(), closer_than_inverse, prediction_rms.size());
  EXPECT_GT(kinds[PairKind::kCross], 0);
  EXPECT_GT(kinds[PairKind::kRig], 0);
}

TEST(SurveyPairPlanner, ALargeLayoutIsPlannedWithoutGoingQuadratic) {
  Result<SynthParams> params = SynthPreset("demo");
  ASSERT_TRUE(params.ok());
  params->strips = 6;
  params->frames = 800;
  params->duplicates = 0;
  params->blurred = 0;
  Result<SynthLayout> layout = SynthLayout::Create(*params);
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  const Survey survey = SurveyOf(*layout);
  const int n = static_cast<int>(survey.images.size());
  std::vector<Eigen::Matrix3d> truth;
  for (int i = 0; i < n; ++i) truth.push_back(layout->TrueCanvasFromImage(i));

  const auto start = std::chrono::steady_clock::now();
  const std::vector<SurveyPair> plan = PlanSurveyPairs(survey, PairPlanOptions{});
  const double seconds = Seconds(start);
  const int overlapping = ExpectPlanCoversTruth(survey, truth, plan, 0.15);
  std::map<PairKind, int> kinds;
  for (const SurveyPair& p : plan) ++kinds[p.kind];
  const double all_pairs = 0.5 * n * (n - 1.0);
  std::printf(
      "  %d images: %zu pairs planned in %.3f s (%d along, %d rig, %d cross; %.1f per "
      "image), %d truly overlap >= 15%%, all pairs would be %.0f\n",
      n, plan.size(), seconds, kinds[PairKind::kAlong], kinds[PairKind::kRig],
      kinds[PairKind::kCross], double(plan.size()) / n, overlapping, all_pairs);
  EXPECT_GE(n, 9000);
  EXPECT_LT(static_cast<double>(plan.size()), 20.0 * n);
  EXPECT_LT(static_cast<double>(plan.size()), 5e-3 * all_pairs);
}

TEST(SurveyPairPlanner, UnposedPairsFollowTheOrder) {
  Survey s;
  s.cameras.resize(2);
  for (int order : {0, 1, 2, 5}) {  // the gap after 2 is no missing instant
    for (int camera : {0, 1}) {
      SurveyImage im;
      im.camera = camera;
      im.order = order;
      im.path = "o" + std::to_string(order) + "c" + std::to_string(camera);
      s.images.push_back(im);
    }
  }
  const std::vector<SurveyPair> plan = PlanSurveyPairs(s, PairPlanOptions{});
  std::set<std::tuple<std::string, std::string, PairKind>> got;
  for (const SurveyPair& p : plan) {
    EXPECT_FALSE(p.predicted_a_from_b.has_value());
    got.emplace(s.images[p.a].path, s.images[p.b].path, p.kind);
  }
  // 4 rig pairs; per camera 3 + 2 + 1 = 5 along pairs within 2 instants; 2 x 3 across the
  // cameras at the next instant.
  EXPECT_EQ(plan.size(), 4u + 10u + 6u);
  EXPECT_TRUE(got.count({"o0c0", "o0c1", PairKind::kRig}));
  EXPECT_TRUE(got.count({"o0c0", "o2c0", PairKind::kAlong}));
  EXPECT_TRUE(got.count({"o2c1", "o5c1", PairKind::kAlong}));
  EXPECT_TRUE(got.count({"o1c1", "o2c0", PairKind::kAlong}));
  EXPECT_FALSE(got.count({"o0c0", "o2c1", PairKind::kAlong}));
  EXPECT_FALSE(got.count({"o0c0", "o5c0", PairKind::kAlong}));
}

TEST_F(SurveyMatchingTest, MatchesAgreeWithTheTruth) {
  const SurveyMatches& r = *first_;
  const std::vector<SurveyPair> plan = PlanSurveyPairs(*survey_, Options().plan);
  ASSERT_EQ(r.matches.size(), plan.size());
  int along_rig = 0, along_rig_good = 0, ok = 0;
  double worst_point = 0;
  int points = 0, points_within_1px = 0;
  for (size_t k = 0; k < r.matches.size(); ++k) {
    const SurveyMatch& m = r.matches[k];
    EXPECT_EQ(m.pair.a, plan[k].a);
    EXPECT_EQ(m.pair.b, plan[k].b);
    const double overlap = TrueOverlapOf(m.pair.a, m.pair.b);
    const double rms = m.match.ok ? RmsVsTruth(m) : -1;
    const Camera& c = survey_->cameras[survey_->images[m.pair.b].camera];
    const double predicted_rms =
        RmsOverOverlap(*m.pair.predicted_a_from_b, TrueAFromB(m.pair.a, m.pair.b), c.width,
                       c.height, c.width, c.height);
    std::printf(
        "  %-52s true overlap %.2f, prediction %5.1f px off: %s seed %-9s %4d inliers, "
        "%3zu kept, rms %.3f px %s\n",
        Name(m.pair).c_str(), overlap, predicted_rms, m.match.ok ? "ok  " : "FAIL",
        MatchSeedName(m.match.seed), m.match.inliers, m.match.pairs.size(), rms,
        m.match.failure.c_str());
    if (m.pair.kind != PairKind::kCross && overlap >= 0.15) {
      ++along_rig;
      along_rig_good += m.match.ok && rms < 0.5;
    }
    if (!m.match.ok) continue;
    ++ok;
    // An accepted match is never wrong, whatever its kind.
    EXPECT_LT(rms, 1.0) << Name(m.pair);
    EXPECT_LE(static_cast<int>(m.match.pairs.size()), Options().max_points_per_pair);
    EXPECT_GE(m.match.inliers, static_cast<int>(m.match.pairs.size()));
    const Eigen::Matrix3d t = TrueAFromB(m.pair.a, m.pair.b);
    for (const PointPair& pp : m.match.pairs) {
      const double e = (ApplyHomography(t, pp.point_in_b) - pp.point_in_a).norm();
      worst_point = std::max(worst_point, e);
      ++points;
      points_within_1px += e < 1.0;
    }
  }
  std::printf(
      "  %d of %d along/rig pairs overlapping >= 15%% within 0.5 px; %d of %zu pairs ok "
      "(%d failed); %d of %d point pairs within 1 px of the truth, worst %.2f px; "
      "%d images loaded, peak %d pyramids; %.2f s\n",
      along_rig_good, along_rig, ok, r.matches.size(), r.failed, points_within_1px, points,
      worst_point, r.images_loaded, r.peak_pyramids, first_seconds_);
  ASSERT_GT(along_rig, 0);
  EXPECT_GE(along_rig_good, 0.9 * along_rig);
  EXPECT_GT(points, 0);
  EXPECT_GE(points_within_1px, 0.99 * points);
  EXPECT_LT(worst_point, 2.0);
  EXPECT_EQ(r.reused, 0);
  EXPECT_LE(r.peak_pyramids, Options().max_pyramids);
  EXPECT_GE(r.images_loaded, static_cast<int>(survey_->images.size()));
}

TEST_F(SurveyMatchingTest, KeptPointsAreASpreadSubsetOfTheStoredMatch) {
  int checked = 0;
  const uint64_t fingerprint = Options().match.MatchFingerprint();
  for (const SurveyMatch& m : first_->matches) {
    if (!m.match.ok || m.match.inliers <= Options().max_points_per_pair) continue;
    const SurveyImage &a = survey_->images[m.pair.a], &b = survey_->images[m.pair.b];
    Result<PairMatch> full =
        store_->GetMatch(SurveyImageKey(a, survey_->cameras[a.camera]),
                         SurveyImageKey(b, survey_->cameras[b.camera]), fingerprint);
    ASSERT_TRUE(full.ok()) << full.status().message();
    EXPECT_EQ(static_cast<int>(full->pairs.size()), m.match.inliers);
    EXPECT_EQ(static_cast<int>(m.match.pairs.size()), Options().max_points_per_pair);
    // Every kept pair is one of the full match's (the store rounds to f32).
    std::set<std::pair<float, float>> in_full;
    for (const PointPair& p : full->pairs) {
      in_full.emplace(static_cast<float>(p.point_in_a.x()), static_cast<float>(p.point_in_a.y()));
    }
    Eigen::AlignedBox2d kept, all;
    for (const PointPair& p : m.match.pairs) {
      kept.extend(p.point_in_a);
      EXPECT_TRUE(in_full.count(
          {static_cast<float>(p.point_in_a.x()), static_cast<float>(p.point_in_a.y())}));
    }
    for (const PointPair& p : full->pairs) all.extend(p.point_in_a);
    // Spread over the overlap, not one busy corner of it.
    EXPECT_GT(kept.sizes().x(), 0.9 * all.sizes().x()) << Name(m.pair);
    EXPECT_GT(kept.sizes().y(), 0.9 * all.sizes().y()) << Name(m.pair);
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST_F(SurveyMatchingTest, ASecondRunReusesEveryPair) {
  const auto start = std::chrono::steady_clock::now();
  Progress progress("matching", 0, "pairs");
  Result<SurveyMatches> again = MatchSurvey(*survey_, Options(), *store_, &progress);
  const double seconds = Seconds(start);
  ASSERT_TRUE(again.ok()) << again.status().message();
  ASSERT_EQ(again->matches.size(), first_->matches.size());
  EXPECT_EQ(again->reused, static_cast<int>(first_->matches.size()));
  EXPECT_EQ(again->images_loaded, 0);
  EXPECT_EQ(again->failed, first_->failed);
  EXPECT_EQ(progress.total(), static_cast<int64_t>(first_->matches.size()));
  EXPECT_EQ(progress.done(), progress.total());
  for (size_t k = 0; k < first_->matches.size(); ++k) {
    const PairMatch &x = first_->matches[k].match, &y = again->matches[k].match;
    EXPECT_EQ(x.ok, y.ok);
    EXPECT_EQ(x.a_from_b, y.a_from_b);
    EXPECT_EQ(x.inlier_ratio, y.inlier_ratio);
    ASSERT_EQ(x.pairs.size(), y.pairs.size());
    for (size_t i = 0; i < x.pairs.size(); ++i) {
      // The very same numbers, though the store keeps coordinates as f32: the first run goes
      // on with what it stored, so a rerun's solve (and a pose-less run's lens, and the
      // lens-keyed rematch after it) is the first run's.
      EXPECT_EQ(x.pairs[i].point_in_a, y.pairs[i].point_in_a);
      EXPECT_EQ(x.pairs[i].point_in_b, y.pairs[i].point_in_b);
    }
  }
  std::printf("  rerun: %d of %zu pairs reused in %.3f s (first run %.2f s)\n", again->reused,
              again->matches.size(), seconds, first_seconds_);
}

TEST_F(SurveyMatchingTest, TheResultDoesNotDependOnTheCacheSize) {
  SurveyMatchOptions o = Options();
  o.max_pyramids = 3;
  const FeatureStore store(*dir_ / "store_small_cache");
  CopyFeatures(store);
  Result<SurveyMatches> small = MatchSurvey(*survey_, o, store, nullptr);
  ASSERT_TRUE(small.ok()) << small.status().message();
  ASSERT_EQ(small->matches.size(), first_->matches.size());
  EXPECT_LE(small->peak_pyramids, 3);
  EXPECT_EQ(small->reused, 0);
  for (size_t k = 0; k < first_->matches.size(); ++k) {
    const PairMatch &x = first_->matches[k].match, &y = small->matches[k].match;
    EXPECT_EQ(x.ok, y.ok) << Name(first_->matches[k].pair);
    EXPECT_EQ(x.a_from_b, y.a_from_b) << Name(first_->matches[k].pair);
    EXPECT_EQ(x.inliers, y.inliers);
  }
  std::printf("  max_pyramids 3: %d images loaded (24: %d), peak %d\n", small->images_loaded,
              first_->images_loaded, small->peak_pyramids);
}

TEST_F(SurveyMatchingTest, WithoutPosesTheCoarsePassFindsCrossStripPairs) {
  Survey unposed = *survey_;
  for (SurveyImage& im : unposed.images) im.rough_pose.reset();
  ASSERT_FALSE(unposed.has_poses());
  SurveyMatchOptions o = Options();
  const FeatureStore store(*dir_ / "store_unposed");
  CopyFeatures(store);
  const auto start = std::chrono::steady_clock::now();
  Result<SurveyMatches> r = MatchSurvey(unposed, o, store, nullptr);
  const double seconds = Seconds(start);
  ASSERT_TRUE(r.ok()) << r.status().message();
  int cross = 0, cross_ok = 0, cross_good = 0, other_ok = 0, other_good = 0;
  double worst_seed = 0;
  for (const SurveyMatch& m : r->matches) {
    const double overlap = TrueOverlapOf(m.pair.a, m.pair.b);
    const double rms = m.match.ok ? RmsVsTruth(m) : -1;
    if (m.pair.kind == PairKind::kCross) {
      std::printf("  coarse pass: %-52s true overlap %.2f: %s seed %-9s %4d inliers, rms %.3f %s\n",
                  Name(m.pair).c_str(), overlap, m.match.ok ? "ok  " : "FAIL",
                  MatchSeedName(m.match.seed), m.match.inliers, rms, m.match.failure.c_str());
      EXPECT_EQ(std::abs(unposed.images[m.pair.a].strip - unposed.images[m.pair.b].strip), 1);
      ++cross;
      // The pass's own homography seeds the pair; it must be near the truth to be any use.
      ASSERT_TRUE(m.pair.predicted_a_from_b.has_value());
      const Camera& c = unposed.cameras[unposed.images[m.pair.b].camera];
      const double seed_rms =
          RmsOverOverlap(*m.pair.predicted_a_from_b, TrueAFromB(m.pair.a, m.pair.b), c.width,
                         c.height, c.width, c.height);
      worst_seed = std::max(worst_seed, seed_rms);
      // Proposals are images that really overlap, not chance descriptor matches.
      EXPECT_GT(overlap, 0.05) << Name(m.pair);
      if (m.match.ok) {
        ++cross_ok;
        cross_good += rms < 0.5;
      }
    } else {
      EXPECT_FALSE(m.pair.predicted_a_from_b.has_value());
    }
    if (m.pair.kind != PairKind::kCross && !m.match.ok) {
      std::printf("  unposed %-52s true overlap %.2f: FAIL %s\n", Name(m.pair).c_str(), overlap,
                  m.match.failure.c_str());
    }
    if (m.pair.kind != PairKind::kCross && m.match.ok) {
      ++other_ok;
      other_good += rms < 0.5;
    }
    if (m.match.ok) {
      EXPECT_LT(rms, 1.0) << Name(m.pair);
    }
  }
  std::printf(
      "  unposed: %zu pairs (%d cross from the coarse pass, %d ok, %d within 0.5 px, "
      "seeds within %.1f px); along/rig %d ok, %d within 0.5 px; %.2f s\n",
      r->matches.size(), cross, cross_ok, cross_good, worst_seed, other_ok, other_good, seconds);
  EXPECT_LT(worst_seed, 20.0);
  EXPECT_GE(cross_ok, 2);
  EXPECT_EQ(cross_good, cross_ok);
}

TEST_F(SurveyMatchingTest, AMissingImageIsAnErrorNamingIt) {
  Survey broken = *survey_;
  broken.images[5].file = *dir_ / "nowhere" / "gone.jpg";
  Result<SurveyMatches> r = MatchSurvey(broken, Options(), *store_, nullptr);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(r.status().message(), HasSubstr("gone.jpg"));
}

TEST_F(SurveyMatchingTest, ACorruptImageIsAnErrorNamingIt) {
  const std::filesystem::path bad = *dir_ / "corrupt.jpg";
  std::ofstream(bad, std::ios::binary) << "not a JPEG at all";
  Survey broken = *survey_;
  broken.images[3].file = bad;
  Result<SurveyMatches> r = MatchSurvey(broken, Options(), *store_, nullptr);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_THAT(r.status().message(), HasSubstr("corrupt.jpg"));
}

TEST_F(SurveyMatchingTest, BadOptionsAreRefusedNamingTheField) {
  SurveyMatchOptions o = Options();
  o.max_pyramids = 1;
  Result<SurveyMatches> r = MatchSurvey(*survey_, o, *store_, nullptr);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("max_pyramids"));
  PairPlanOptions p;
  p.min_overlap = 2;
  EXPECT_THAT(p.Check().message(), HasSubstr("min_overlap"));
}

}  // namespace
}  // namespace soffit
