// Frame selection on a synthetic survey denser than stitching needs: eight instants per strip
// at 80% overlap, one motion-blurred instant and one near-duplicate (the truck paused).
// Everything is judged against the generator's truth: which frames are blurred or repeat
// another, and the true overlap of two frames from their footprints on the plane.
#include "engine/select/frame_selector.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/synth/footprint.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using ::testing::StartsWith;

// The band from 70% up: consecutive instants overlap by 80% and every second one by 60%, so
// each regular instant is the farthest one in it and only the planted frames should go.
FrameSelectorOptions LooseBand() {
  FrameSelectorOptions options;
  options.overlap_low = 0.70;
  options.overlap_high = 1.0;
  return options;
}

class FrameSelectorTest : public ::testing::Test {
 protected:
  // The survey, its truth and the two selections most tests look at are made once: the
  // selection reads and analyses every instant (a few seconds on two cores).
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(::testing::TempDir()) / "soffit_frame_selector_test");
    fs::remove_all(*dir_);
    const auto r = soffit::testing::RunSoffit(
        "--quiet synth --preset tiny --frames 8 --overlap 0.8 --duplicates 1 --blurred 1 -o " +
        dir_->string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    Result<Survey> s = LoadSurvey(*dir_ / "survey.json");
    ASSERT_TRUE(s.ok()) << s.status().message();
    survey_ = new Survey(std::move(s).value());
    Result<SynthTruth> t = LoadSynthTruth(*dir_);
    ASSERT_TRUE(t.ok()) << t.status().message();
    truth_ = new SynthTruth(std::move(t).value());
    ASSERT_EQ(truth_->images.size(), survey_->images.size());
    default_ = new FrameSelection(FrameSelector(FrameSelectorOptions{}).Select(*survey_));
    loose_ = new FrameSelection(FrameSelector(LooseBand()).Select(*survey_));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete survey_;
    delete truth_;
    delete default_;
    delete loose_;
  }
  void SetUp() override {
    ASSERT_NE(default_, nullptr) << "the suite's set-up failed";
    ASSERT_NE(loose_, nullptr);
  }

  // Area of frame a that frame b also sees, as a fraction of a's area, from the true poses.
  static double TrueOverlap(int a, int b) {
    return FootprintOverlap(survey_->cameras[survey_->images[a].camera],
                            truth_->images[a].world_from_camera,
                            survey_->cameras[survey_->images[b].camera],
                            truth_->images[b].world_from_camera, truth_->canvas.plane, 200);
  }
  static bool Blurred(int i) { return truth_->images[i].blur_px > 0; }
  static const std::string& Path(int i) { return survey_->images[i].path; }

  static std::map<int, std::string> Reasons(const FrameSelection& s) {
    std::map<int, std::string> out;
    for (const auto& d : s.dropped) out[d.image] = d.reason;
    return out;
  }

  // Blurred instants go as blurred; of a near-duplicate and the frame it repeats (both
  // sharp) exactly one goes, as redundant; nothing else goes. A duplicate of a blurred frame
  // is its sharp stand-in and stays.
  static void ExpectOnlyPlantedFramesDropped(const FrameSelection& s) {
    const std::map<int, std::string> reasons = Reasons(s);
    std::set<int> planted;
    for (int i = 0; i < static_cast<int>(survey_->images.size()); ++i) {
      if (Blurred(i)) {
        planted.insert(i);
        ASSERT_TRUE(reasons.count(i)) << Path(i) << " is blurred but kept";
        EXPECT_THAT(reasons.at(i), StartsWith("blurred: ")) << Path(i);
      }
      const int of = truth_->images[i].duplicate_of;
      if (of >= 0 && !Blurred(of)) {
        planted.insert(i);
        planted.insert(of);
        EXPECT_NE(reasons.count(i), reasons.count(of))
            << Path(i) << " repeats " << Path(of) << ": exactly one of them should go";
        for (int j : {i, of}) {
          if (reasons.count(j)) {
            EXPECT_THAT(reasons.at(j), StartsWith("redundant: ")) << Path(j);
          }
        }
      }
    }
    for (const auto& [i, reason] : reasons) {
      EXPECT_TRUE(planted.count(i)) << Path(i) << " dropped: " << reason;
    }
  }

  static void Print(const FrameSelection& s) {
    for (const auto& d : s.dropped)
      std::printf("  dropped %s: %s\n", Path(d.image).c_str(), d.reason.c_str());
  }

  static fs::path* dir_;
  static Survey* survey_;
  static SynthTruth* truth_;
  static FrameSelection* default_;
  static FrameSelection* loose_;
};
fs::path* FrameSelectorTest::dir_ = nullptr;
Survey* FrameSelectorTest::survey_ = nullptr;
SynthTruth* FrameSelectorTest::truth_ = nullptr;
FrameSelection* FrameSelectorTest::default_ = nullptr;
FrameSelection* FrameSelectorTest::loose_ = nullptr;

TEST_F(FrameSelectorTest, DefaultBandDropsBlurredRedundantAndKeepsOverlapInBand) {
  const FrameSelectorOptions options;
  const FrameSelection& s = *default_;
  Print(s);
  const std::map<int, std::string> reasons = Reasons(s);
  EXPECT_EQ(s.kept_images.size() + s.dropped.size(), survey_->images.size());

  int blurred = 0, duplicates = 0;
  for (int i = 0; i < static_cast<int>(survey_->images.size()); ++i) {
    if (Blurred(i)) {
      ++blurred;
      ASSERT_TRUE(reasons.count(i)) << Path(i) << " is blurred but kept";
      EXPECT_THAT(reasons.at(i), StartsWith("blurred: ")) << Path(i);
    }
    const int of = truth_->images[i].duplicate_of;
    if (of >= 0 && !Blurred(of)) {
      ++duplicates;
      // A near-duplicate pair keeps at most one frame, and what goes is redundant.
      EXPECT_TRUE(reasons.count(i) || reasons.count(of))
          << Path(i) << " and the frame it repeats are both kept";
      for (int j : {i, of}) {
        if (reasons.count(j)) {
          EXPECT_THAT(reasons.at(j), StartsWith("redundant: ")) << Path(j);
        }
      }
    }
  }
  ASSERT_GT(blurred, 0) << "the survey should have a blurred instant";
  ASSERT_GT(duplicates, 0) << "the survey should have a near-duplicate instant";
  // At 80% overlap every other regular instant is redundant at 55-65%.
  EXPECT_LT(s.kept_instants, s.instants - 4) << "the walk dropped hardly more than the planted";

  // Every estimate the walk made against the footprints' overlap.
  double worst = 0, sum = 0;
  int ok = 0;
  for (const OverlapStep& step : s.steps) {
    if (!step.estimate.ok) continue;
    const double truth = TrueOverlap(step.from_image, step.to_image);
    const double error = std::abs(step.estimate.ratio - truth);
    std::printf("  s%d order %d -> %d: estimated %.3f, true %.3f (%d inliers of %d)%s\n",
                step.strip, step.from_order, step.to_order, step.estimate.ratio, truth,
                step.estimate.inliers, step.estimate.matches, step.kept ? " kept" : "");
    EXPECT_NEAR(step.estimate.ratio, truth, 0.05)
        << "s" << step.strip << " order " << step.from_order << " -> " << step.to_order;
    worst = std::max(worst, error);
    sum += error;
    ++ok;
  }
  ASSERT_GE(ok, 10);
  std::printf("  overlap error over %d estimates: mean %.4f, max %.4f\n", ok, sum / ok, worst);

  // Consecutive kept instants (their analysis frames) truly overlap by at least the band's
  // low end, and by no more than its high end unless the walk had no choice.
  for (const OverlapStep& step : s.steps) {
    if (!step.kept) continue;
    const double truth = TrueOverlap(step.from_image, step.to_image);
    EXPECT_GE(truth, options.overlap_low - 0.05)
        << "s" << step.strip << " order " << step.from_order << " -> " << step.to_order;
    if (!step.above_band) {
      EXPECT_LE(truth, options.overlap_high + 0.05)
          << "s" << step.strip << " order " << step.from_order << " -> " << step.to_order;
    }
  }

  // Whole instants: every camera of an instant shares its fate.
  std::map<std::pair<int, int>, std::set<bool>> fate;
  for (int i = 0; i < static_cast<int>(survey_->images.size()); ++i) {
    fate[{survey_->images[i].strip, survey_->images[i].order}].insert(reasons.count(i) == 0);
  }
  for (const auto& [instant, kept] : fate) {
    EXPECT_EQ(kept.size(), 1u) << "s" << instant.first << " order " << instant.second;
  }
}

TEST_F(FrameSelectorTest, ABandEveryRegularStepPassesDropsOnlyThePlantedFrames) {
  Print(*loose_);
  ExpectOnlyPlantedFramesDropped(*loose_);
}

TEST_F(FrameSelectorTest, AnotherAnalysisCameraMakesTheSameChoices) {
  FrameSelectorOptions options = LooseBand();
  options.camera = 1;
  const FrameSelection s = FrameSelector(options).Select(*survey_);
  ExpectOnlyPlantedFramesDropped(s);
  EXPECT_EQ(s.kept_images, loose_->kept_images);
}

TEST_F(FrameSelectorTest, TheResultDoesNotDependOnTheLookaheadBatch) {
  FrameSelectorOptions one;
  one.lookahead_batch = 1;
  ASSERT_NE(one.lookahead_batch, FrameSelectorOptions{}.lookahead_batch);
  const FrameSelection s = FrameSelector(one).Select(*survey_);
  EXPECT_EQ(s.kept_images, default_->kept_images);
  ASSERT_EQ(s.steps.size(), default_->steps.size());
  for (size_t i = 0; i < s.steps.size(); ++i) {
    EXPECT_EQ(s.steps[i].to_order, default_->steps[i].to_order);
    EXPECT_EQ(s.steps[i].estimate.ratio, default_->steps[i].estimate.ratio);
  }
}

TEST_F(FrameSelectorTest, SelectedSurveyHoldsTheKeptImagesInOrder) {
  const Survey selected = SelectedSurvey(*survey_, *default_);
  ASSERT_EQ(selected.images.size(), default_->kept_images.size());
  for (size_t i = 0; i < selected.images.size(); ++i) {
    EXPECT_EQ(selected.images[i].path, Path(default_->kept_images[i]));
  }
  EXPECT_EQ(selected.cameras.size(), survey_->cameras.size());
  EXPECT_EQ(selected.lines.size(), survey_->lines.size());
  EXPECT_TRUE(ValidateSurvey(selected).ok());
}

TEST_F(FrameSelectorTest, AFrameWithItselfOverlapsFullyAndAShiftIsMeasured) {
  Result<GrayImage> g = GrayImage::Read(survey_->images[0].file);
  ASSERT_TRUE(g.ok()) << g.status().message();
  const FrameSelector selector{FrameSelectorOptions{}};
  const FrameAnalysis a = selector.Analyse(g->view());
  const OverlapEstimate self = selector.EstimateOverlap(a, a);
  ASSERT_TRUE(self.ok);
  EXPECT_DOUBLE_EQ(self.ratio, 1.0);

  // The same pixels shifted 96 right and 40 down: the copy's (0, 0) is the original's
  // (96, 40), so content moves by (-96, -40) and R = (640 - 96)(480 - 40) / (640 x 480).
  const int dx = 96, dy = 40;
  GrayImage shifted(g->width() - dx, g->height() - dy);
  for (int y = 0; y < shifted.height(); ++y) {
    std::copy_n(g->data() + static_cast<size_t>(y + dy) * g->width() + dx, shifted.width(),
                shifted.mutable_row(y));
  }
  const FrameAnalysis b = selector.Analyse(shifted.view());
  const OverlapEstimate e = selector.EstimateOverlap(a, b);
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.displacement_px.x(), -dx, 0.3);
  EXPECT_NEAR(e.displacement_px.y(), -dy, 0.3);
  EXPECT_NEAR(e.ratio, (640.0 - dx) * (480.0 - dy) / (640.0 * 480.0), 1e-3);
}

TEST(FrameSelectorOptionsTest, CheckNamesTheBadField) {
  EXPECT_TRUE(FrameSelectorOptions{}.Check().ok());
  FrameSelectorOptions o;
  o.overlap_low = 0.7;
  o.overlap_high = 0.6;
  EXPECT_THAT(o.Check().message(), StartsWith("FrameSelectorOptions.overlap_high"));
  o = {};
  o.min_sharpness_ratio = 1.5;
  EXPECT_THAT(o.Check().message(), StartsWith("FrameSelectorOptions.min_sharpness_ratio"));
  o = {};
  o.lookahead_batch = 0;
  EXPECT_FALSE(o.Check().ok());
  EXPECT_THROW(FrameSelector{o}, StatusError);
}

}  // namespace
}  // namespace soffit
