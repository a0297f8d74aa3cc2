// The hierarchical aligner on synthetic surveys, with matches made from the truth (so these
// tests measure the solver, not the matcher): exact recovery without noise, accuracy with
// noise, robustness to corrupted pairs, the rig constraint, disconnected strips, pose-less
// input.
#include "engine/align/survey_aligner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "engine/align/rigid_2d.h"
#include "engine/match/homography_fit.h"
#include "io/canvas.h"
#include "io/survey_json.h"
#include "tools/synth/synth_scene.h"

namespace soffit {
namespace {

struct Fixture {
  SynthScene scene;
  Survey survey;
  std::vector<Eigen::Matrix3d> truth;  // canvas_from_image of the truth canvas
};

// The scene of `p`, its survey and the true canvas_from_image of every image.
Fixture MakeFixture(const SynthParams& p) {
  Fixture f;
  f.scene = BuildSynthScene(p).value();
  f.survey = f.scene.layout.MakeSurvey(*f.scene.surface, "/nonexistent/survey.json");
  for (size_t i = 0; i < f.survey.images.size(); ++i) {
    f.truth.push_back(f.scene.layout.TrueCanvasFromImage(static_cast<int>(i)));
  }
  return f;
}

// The tiny preset cut to strips x frames, without its near-duplicate and blurred frames.
SynthParams TinyParams(int strips, int frames) {
  SynthParams p = SynthPreset("tiny").value();
  p.strips = strips;
  p.frames = frames;
  p.duplicates = 0;
  p.blurred = 0;
  return p;
}

Fixture MakeFixture(int strips, int frames) { return MakeFixture(TinyParams(strips, frames)); }

bool Inside(const Camera& c, const Eigen::Vector2d& p, double margin = 2) {
  return p.x() >= margin && p.y() >= margin && p.x() <= c.width - 1 - margin &&
         p.y() <= c.height - 1 - margin;
}

// Matches from the truth: a grid of points of B mapped into A, with optional noise. With
// `recorded` the points are where each camera's lens records them (the truth maps undistorted
// pixels), as a matcher finds them in distorted photos.
SurveyMatches TruthMatches(const Fixture& f, double noise_px, uint64_t seed,
                           bool recorded = false) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px > 0 ? noise_px : 1.0);
  SurveyMatches out;
  const int n = static_cast<int>(f.survey.images.size());
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      const SurveyImage& ia = f.survey.images[a];
      const SurveyImage& ib = f.survey.images[b];
      if (std::abs(ia.strip - ib.strip) > 1) continue;
      const Camera& ca = f.survey.cameras[ia.camera];
      const Camera& cb = f.survey.cameras[ib.camera];
      const Eigen::Matrix3d a_from_b = f.truth[a].inverse() * f.truth[b];
      SurveyMatch sm;
      sm.pair.a = a;
      sm.pair.b = b;
      sm.pair.kind = ia.strip != ib.strip ? PairKind::kCross
                     : ia.order == ib.order ? PairKind::kRig
                                            : PairKind::kAlong;
      for (int gy = 0; gy < 12; ++gy) {
        for (int gx = 0; gx < 16; ++gx) {
          Eigen::Vector2d pb((gx + 0.5) * cb.width / 16.0, (gy + 0.5) * cb.height / 12.0);
          Eigen::Vector2d pa = ApplyHomography(a_from_b, pb);
          if (recorded) {
            pa = ca.DistortPixel(pa);
            pb = cb.DistortPixel(pb);
          }
          if (!Inside(ca, pa) || !Inside(cb, pb)) continue;
          PointPair pp;
          pp.point_in_a = pa;
          pp.point_in_b = pb;
          if (noise_px > 0) {
            pp.point_in_a += Eigen::Vector2d(noise(rng), noise(rng)) / std::sqrt(2.0);
            pp.point_in_b += Eigen::Vector2d(noise(rng), noise(rng)) / std::sqrt(2.0);
          }
          sm.match.pairs.push_back(pp);
        }
      }
      if (sm.match.pairs.size() < 20) continue;
      sm.match.ok = true;
      sm.match.inliers = static_cast<int>(sm.match.pairs.size());
      sm.match.tentative = sm.match.inliers;
      sm.match.inlier_ratio = 0.95;
      sm.match.a_from_b = a_from_b / a_from_b(2, 2);
      out.matches.push_back(std::move(sm));
    }
  }
  return out;
}

struct Errors {
  double median = 0, max = 0, scale = 1;
  int placed = 0;
};

// Registration error against the truth on a grid of every placed image's recorded pixels,
// after removing the best rigid motion (and, with `similarity`, the best scale) of the
// canvas. The truth undistorts with the true camera, the solution with the lens it carries
// (a pose-less one's), or else with the same.
Errors RegistrationError(const Fixture& f, const Alignment& a, bool similarity) {
  std::vector<Eigen::Vector2d> sol, tru;
  for (const AlignedImage& im : a.images) {
    if (!im.placed) continue;
    // The truth's camera of the image (a folder form may merge cameras the truth tells apart).
    const Camera& c = f.survey.cameras[f.survey.images[im.index].camera];
    const Camera solved = AlignedCamera(a, f.survey.cameras, im.camera);
    for (int gy = 0; gy < 5; ++gy) {
      for (int gx = 0; gx < 5; ++gx) {
        const Eigen::Vector2d p(gx * (c.width - 1) / 4.0, gy * (c.height - 1) / 4.0);
        // Both canvases in metres on the plane, then in truth pixels.
        sol.push_back(a.canvas.UvFromCanvas(
                          ApplyHomography(im.canvas_from_image, solved.UndistortPixel(p))) /
                      f.scene.layout.canvas().gsd_m);
        tru.push_back(f.scene.layout.canvas().UvFromCanvas(
                          ApplyHomography(f.truth[im.index], c.UndistortPixel(p))) /
                      f.scene.layout.canvas().gsd_m);
      }
    }
  }
  Errors e;
  if (similarity) {
    Eigen::Vector2d ms = Eigen::Vector2d::Zero(), mt = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < sol.size(); ++i) ms += sol[i], mt += tru[i];
    ms /= sol.size();
    mt /= sol.size();
    double ss = 0, st = 0;
    for (size_t i = 0; i < sol.size(); ++i) {
      ss += (sol[i] - ms).squaredNorm();
      st += (tru[i] - mt).squaredNorm();
    }
    e.scale = std::sqrt(st / ss);
    for (auto& p : sol) p = mt + (p - ms) * e.scale;
  }
  const Rigid2d fit = FitRigid2d(sol, tru, false);
  std::vector<double> d;
  for (size_t i = 0; i < sol.size(); ++i) d.push_back((fit.Apply(sol[i]) - tru[i]).norm());
  std::sort(d.begin(), d.end());
  e.median = d[d.size() / 2];
  e.max = d.back();
  for (const AlignedImage& im : a.images) e.placed += im.placed;
  return e;
}

// The survey as the folder form gives it: no rough poses, no surveyed planes.
Survey Poseless(Survey survey) {
  for (SurveyImage& im : survey.images) im.rough_pose.reset();
  survey.planes.clear();
  return survey;
}

// The pose-less cases' shared bounds (similarity gauge): every image placed, median under
// 0.25 px, max under 1.5 px. Returns the errors for the caller's own checks and messages.
Errors ExpectPoselessBounds(const Fixture& f, const Alignment& a) {
  const Errors e = RegistrationError(f, a, true);
  EXPECT_EQ(e.placed, static_cast<int>(f.survey.images.size()));
  EXPECT_LT(e.median, 0.25);
  EXPECT_LT(e.max, 1.5);
  return e;
}

AlignOptions Quiet() {
  AlignOptions o;
  o.group_size = 4;
  o.threads = 2;
  return o;
}

TEST(SurveyAlignerTest, RecoversANoiseFreeSurveyExactly) {
  const Fixture f = MakeFixture(3, 8);
  const SurveyMatches matches = TruthMatches(f, 0, 1);
  const AlignInput input{&f.survey, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  const Errors e = RegistrationError(f, a, /*similarity=*/true);
  EXPECT_EQ(e.placed, static_cast<int>(f.survey.images.size()));
  EXPECT_LT(e.max, 0.02) << "median " << e.median;
  // Without markers the scale rests on the rough poses alone; it stays within their noise.
  EXPECT_NEAR(e.scale, 1.0, 0.02);
  EXPECT_EQ(a.levels, (std::vector<std::string>{"group", "strip", "plane", "global"}));
  EXPECT_GT(a.loop_closures, 0);
  for (const PairResidual& r : a.pairs) {
    EXPECT_TRUE(r.used) << r.a << "-" << r.b << ": " << r.dropped;
    EXPECT_LT(r.rms_px, 0.02);
  }
}

TEST(SurveyAlignerTest, MarkersFixScaleAndPosition) {
  const Fixture f = MakeFixture(3, 8);
  const SurveyMatches matches = TruthMatches(f, 0, 1);
  AlignInput input{&f.survey, &matches, {}, {}};
  const CanvasGeometry& canvas = f.scene.layout.canvas();
  for (size_t i = 0; i < f.survey.images.size(); ++i) {
    const Camera& c = f.survey.cameras[f.survey.images[i].camera];
    for (size_t m = 0; m < f.survey.markers.size(); ++m) {
      const Eigen::Vector2d on_canvas =
          canvas.CanvasFromUv(canvas.plane.UvOf(f.survey.markers[m].position));
      const Eigen::Vector2d in_image = ApplyHomography(f.truth[i].inverse(), on_canvas);
      if (Inside(c, in_image, 40)) {
        input.markers.push_back({static_cast<int>(i), static_cast<int>(m), in_image});
      }
    }
  }
  ASSERT_GE(input.markers.size(), 4u);
  const Alignment a = AlignSurvey(input, Quiet()).value();
  const Errors e = RegistrationError(f, a, /*similarity=*/false);
  EXPECT_LT(e.max, 0.05) << "median " << e.median;
}

TEST(SurveyAlignerTest, NoisyMatchesStayWithinBounds) {
  const Fixture f = MakeFixture(3, 8);
  const SurveyMatches matches = TruthMatches(f, 0.3, 7);
  const AlignInput input{&f.survey, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  const Errors e = RegistrationError(f, a, true);
  EXPECT_LT(e.median, 0.1);
  EXPECT_LT(e.max, 0.4);
}

TEST(SurveyAlignerTest, CorruptedPairsAreDroppedAndTheBoundStillHolds) {
  const Fixture f = MakeFixture(3, 8);
  SurveyMatches matches = TruthMatches(f, 0.3, 7);
  // A tenth of the pairs get wrong point pairs: B's points of another, unrelated place.
  std::mt19937_64 rng(3);
  std::vector<int> corrupted;
  for (size_t m = 0; m < matches.matches.size(); m += 10) {
    auto& pairs = matches.matches[m].match.pairs;
    const Eigen::Vector2d offset(std::uniform_real_distribution<double>(40, 120)(rng),
                                 std::uniform_real_distribution<double>(-80, 80)(rng));
    for (PointPair& pp : pairs) pp.point_in_b += offset;
    corrupted.push_back(static_cast<int>(m));
  }
  const AlignInput input{&f.survey, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  const Errors e = RegistrationError(f, a, true);
  EXPECT_LT(e.median, 0.1);
  EXPECT_LT(e.max, 0.4);
  for (int m : corrupted) {
    EXPECT_FALSE(a.pairs[m].used) << "corrupted pair " << a.pairs[m].a << "-" << a.pairs[m].b;
    EXPECT_NE(a.pairs[m].dropped.find("residual"), std::string::npos) << a.pairs[m].dropped;
  }
}

TEST(SurveyAlignerTest, RigCamerasKeepTheirFixedRelativePose) {
  const Fixture f = MakeFixture(2, 6);
  const SurveyMatches matches = TruthMatches(f, 0.3, 11);
  const AlignInput input{&f.survey, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  int checked = 0;
  for (const AlignedImage& x : a.images) {
    for (const AlignedImage& y : a.images) {
      if (x.index >= y.index || x.strip != y.strip || x.order != y.order) continue;
      ASSERT_TRUE(x.world_from_camera && y.world_from_camera);
      const Pose x_from_y = x.world_from_camera->Inverse() * *y.world_from_camera;
      const Pose expected = f.survey.cameras[x.camera].rig_from_camera.Inverse() *
                            f.survey.cameras[y.camera].rig_from_camera;
      EXPECT_LT((x_from_y.position - expected.position).norm(), 1e-9);
      EXPECT_LT((x_from_y.rotation - expected.rotation).norm(), 1e-9);
      ++checked;
    }
  }
  EXPECT_GT(checked, 0);
}

TEST(SurveyAlignerTest, ADisconnectedStripIsReportedNotPlaced) {
  const Fixture f = MakeFixture(3, 6);
  SurveyMatches matches = TruthMatches(f, 0, 1);
  std::erase_if(matches.matches, [&](const SurveyMatch& m) {
    return m.pair.kind == PairKind::kCross &&
           (f.survey.images[m.pair.a].strip == 2 || f.survey.images[m.pair.b].strip == 2);
  });
  const AlignInput input{&f.survey, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  int unplaced = 0;
  for (const AlignedImage& im : a.images) {
    EXPECT_EQ(im.placed, im.strip != 2) << im.path;
    if (!im.placed) {
      ++unplaced;
      EXPECT_FALSE(im.reason.empty());
    }
  }
  EXPECT_GT(unplaced, 0);
  int listed = 0;
  for (const Dropped& d : a.dropped) listed += d.what.rfind("image ", 0) == 0;
  EXPECT_EQ(listed, unplaced);
  const Errors e = RegistrationError(f, a, true);
  EXPECT_LT(e.max, 0.02);
}

TEST(SurveyAlignerTest, EveryLevelSelectionAligns) {
  const Fixture f = MakeFixture(3, 8);
  const SurveyMatches matches = TruthMatches(f, 0.3, 5);
  for (const char* levels : {"chain", "group,strip", "group,strip,plane", "global",
                             "chain,global", "group,strip,plane,global"}) {
    AlignOptions o = Quiet();
    ASSERT_TRUE(o.SetLevels(levels).ok());
    const AlignInput input{&f.survey, &matches, {}, {}};
    const Alignment a = AlignSurvey(input, o).value();
    const Errors e = RegistrationError(f, a, true);
    EXPECT_EQ(e.placed, static_cast<int>(f.survey.images.size())) << levels;
    // Without the plane step strips rest on their priors; with it, pixels.
    const bool aligned_strips = std::string(levels).find("plane") != std::string::npos ||
                                std::string(levels).find("global") != std::string::npos ||
                                std::string(levels).find("chain") != std::string::npos;
    if (aligned_strips) {
      EXPECT_LT(e.median, 1.5) << levels;
    }
  }
  AlignOptions bad;
  EXPECT_FALSE(bad.SetLevels("group,bogus").ok());
}

TEST(SurveyAlignerTest, AlignsWithoutPoses) {
  SynthParams p = TinyParams(2, 6);
  p.k1 = p.k2 = 0;  // the folder form knows no lens
  Fixture f = MakeFixture(p);
  const SurveyMatches matches = TruthMatches(f, 0.3, 2);
  const Survey poseless = Poseless(f.survey);
  const AlignInput input{&poseless, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  EXPECT_FALSE(a.posed);
  const Errors e = RegistrationError(f, a, true);
  EXPECT_EQ(e.placed, static_cast<int>(f.survey.images.size()));
  // Without poses the mean tilt of the frames is unobservable (a global homography of the
  // canvas), and the homography model has no notion of height: accuracy the posed solve
  // does not lose.
  EXPECT_LT(e.median, 1.0);
  EXPECT_LT(e.max, 8.0);
}

// Strips as long as the demo survey's (25 instants, 50 frames each), frames tilted as a real
// rig's are (the synth's 0.3 degree wobble plus each camera's mounting), matches with 0.3 px
// of noise. Two things must hold for the pose-less canvas to stay true: the prior that keeps
// it in shape leaves each frame's true perspective alone (the paper's distortion term, taken
// about pixel (0, 0), bent these strips to a median of 0.9 px, max 6 px, noise or not), and
// the match residuals are in image pixels (in canvas pixels the noise shrinks the frames
// along the strip, median 1.0 px, max 6 px; with both: 0.07 px, max 0.5 px).
TEST(SurveyAlignerTest, AlignsWithoutPosesAlongDemoLengthStrips) {
  SynthParams p = TinyParams(2, 25);
  p.k1 = p.k2 = 0;
  Fixture f = MakeFixture(p);
  const SurveyMatches matches = TruthMatches(f, 0.3, 3);
  const Survey poseless = Poseless(f.survey);
  const AlignInput input{&poseless, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  ExpectPoselessBounds(f, a);
}

// The matches of every pair that holds an image of instant `order` of strip `strip` as a
// motion-blurred frame gives them: each pair's points in that image off by its own random
// stretch about the frame's centre (sigma `stretch`) and by `noise_px` more of noise, so no
// one homography of the blurred frame fits all its pairs. (On the demo survey the blurred
// frames' pairs fit 15 to 25 times worse than the median pair.)
void BlurInstant(const Fixture& f, int strip, int order, double stretch, double noise_px,
                 SurveyMatches* matches) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> unit(0.0, 1.0);
  const auto blurred = [&](int image) {
    const SurveyImage& im = f.survey.images[image];
    return im.strip == strip && im.order == order;
  };
  for (SurveyMatch& sm : matches->matches) {
    for (const bool in_a : {true, false}) {
      const int image = in_a ? sm.pair.a : sm.pair.b;
      if (!blurred(image)) continue;
      const Camera& c = f.survey.cameras[f.survey.images[image].camera];
      const Eigen::Vector2d centre(0.5 * (c.width - 1), 0.5 * (c.height - 1));
      const double sx = stretch * unit(rng), sy = stretch * unit(rng);
      for (PointPair& pp : sm.match.pairs) {
        Eigen::Vector2d& q = in_a ? pp.point_in_a : pp.point_in_b;
        const Eigen::Vector2d d = q - centre;
        q += Eigen::Vector2d(sx * d.x() + noise_px * unit(rng), sy * d.y() + noise_px * unit(rng));
      }
    }
  }
}

// One motion-blurred instant among demo-length strips (its pairs some 15 times worse than
// the rest): with every pair's terms weighted alike, its pairs moved the well-matched frames
// around it (pose-less median 0.23 px, max 0.82 px; posed 0.065 px, max 0.38 px). Weighted
// by their fit (pair_weight.h): 0.066 / 0.27 px and 0.009 / 0.058 px. Its own frames are
// left out of the figures: their content is smeared, and where they land is the least of it.
TEST(SurveyAlignerTest, ABlurredFramesPairsAreTrustedLess) {
  SynthParams p = TinyParams(2, 25);
  p.k1 = p.k2 = 0;
  Fixture f = MakeFixture(p);
  SurveyMatches matches = TruthMatches(f, 0.1, 5);
  BlurInstant(f, 1, 12, 4e-3, 1.0, &matches);
  // The blurred instant's pairs are reported as trusted less, nearly all others fully.
  const auto expect_reported_weights = [&](const Alignment& a, const char* what) {
    int blurred_low = 0, blurred = 0, others_full = 0, others = 0;
    for (const PairResidual& r : a.pairs) {
      if (!r.used) continue;
      const SurveyImage& ia = f.survey.images[r.a];
      const SurveyImage& ib = f.survey.images[r.b];
      const bool touches = (ia.strip == 1 && ia.order == 12) || (ib.strip == 1 && ib.order == 12);
      const bool rig = r.kind == PairKind::kRig;  // both images blurred alike
      if (touches && !rig) {
        ++blurred;
        blurred_low += r.weight < 0.5;
      } else if (!touches) {
        ++others;
        others_full += r.weight == 1.0;
      }
    }
    EXPECT_GT(blurred, 0) << what;
    EXPECT_EQ(blurred_low, blurred) << what;
    EXPECT_GE(others_full, others * 95 / 100) << what;
  };
  const auto without_blurred = [&](Alignment a) {
    for (AlignedImage& im : a.images) {
      if (im.strip == 1 && im.order == 12) im.placed = false;
    }
    return a;
  };
  {
    const Survey poseless = Poseless(f.survey);
    const AlignInput input{&poseless, &matches, {}, {}};
    const Alignment a = AlignSurvey(input, Quiet()).value();
    const Errors e = RegistrationError(f, without_blurred(a), true);
    EXPECT_LT(e.median, 0.12) << "pose-less";
    EXPECT_LT(e.max, 0.5) << "pose-less";
    expect_reported_weights(a, "pose-less");
  }
  {
    const AlignInput input{&f.survey, &matches, {}, {}};
    const Alignment a = AlignSurvey(input, Quiet()).value();
    const Errors e = RegistrationError(f, without_blurred(a), true);
    EXPECT_LT(e.median, 0.03) << "posed";
    EXPECT_LT(e.max, 0.2) << "posed";
    expect_reported_weights(a, "posed");
  }
}

// A return strip photographed with the camera turned half round (the rig fixed to a vehicle
// that turned at the end of the span): its frames' homographies are rotated by 180 degrees.
// The frame prior asks only for a similarity about the centre, so they align as the others
// do (the paper's distortion term pulled every frame towards the reference's axes).
TEST(SurveyAlignerTest, AlignsWithoutPosesAStripTurnedHalfRound) {
  SynthParams p = TinyParams(2, 10);
  p.k1 = p.k2 = 0;
  Fixture f;
  f.scene = BuildSynthScene(p).value();
  f.survey = f.scene.layout.MakeSurvey(*f.scene.surface, "/nonexistent/survey.json");
  for (size_t i = 0; i < f.survey.images.size(); ++i) {
    Eigen::Matrix3d canvas_from_image = f.scene.layout.TrueCanvasFromImage(static_cast<int>(i));
    const Camera& c = f.survey.cameras[f.survey.images[i].camera];
    if (f.survey.images[i].strip == 1) {
      Eigen::Matrix3d turned;  // its own inverse: turned pixel <-> recorded pixel
      turned << -1, 0, c.width - 1, 0, -1, c.height - 1, 0, 0, 1;
      canvas_from_image = canvas_from_image * turned;
    }
    f.truth.push_back(canvas_from_image);
  }
  const SurveyMatches matches = TruthMatches(f, 0.3, 4);
  const Survey poseless = Poseless(f.survey);
  const AlignInput input{&poseless, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  ExpectPoselessBounds(f, a);
}

// Distorted photos (k1 = -0.08, k2 = 0.02 at the true focal length, each of the rig's two
// cameras a little different) in the folder form: no poses, no focal length, no lens. A
// homography cannot map one distorted photo onto another, so the solve estimates k1 and k2
// per camera; they come back within a few percent, and the registration error is that of
// distortion-free photos. With the lens held at none (lens_terms 0) the same matches fit
// tens of times worse.
TEST(SurveyAlignerTest, AlignsWithoutPosesEstimatingTheLens) {
  SynthParams p = TinyParams(2, 10);
  p.k1 = -0.08;
  p.k2 = 0.02;
  Fixture f = MakeFixture(p);
  const SurveyMatches matches = TruthMatches(f, 0.3, 5, /*recorded=*/true);
  Survey poseless = Poseless(f.survey);
  for (Camera& c : poseless.cameras) {  // as io/folder_survey.cpp makes them
    c.fx = c.fy = c.k1 = c.k2 = c.p1 = c.p2 = 0;
    c.cx = (c.width - 1) / 2.0;
    c.cy = (c.height - 1) / 2.0;
  }
  ASSERT_EQ(poseless.cameras.size(), 2u);
  const AlignInput input{&poseless, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  ASSERT_EQ(a.lenses.size(), 2u);
  for (const AlignedLens& lens : a.lenses) {
    const Camera& truth = f.survey.cameras[lens.camera];
    EXPECT_TRUE(lens.estimated);
    EXPECT_DOUBLE_EQ(lens.focal_px, 0.5 * std::hypot(truth.width, truth.height));
    // The truth's lens at the alignment's normalisation (AlignedLens).
    const double s2 = std::pow(lens.focal_px / truth.fx, 2);
    EXPECT_NEAR(lens.k1, truth.k1 * s2, 0.05 * std::abs(truth.k1 * s2)) << lens.camera;
    // k1 and k2 trade against each other; what matters is the radial displacement they make,
    // R rho (k1 rho^2 + k2 rho^4), which agrees with the truth's to a fraction of a pixel out
    // to the corners (rho = 1).
    double worst = 0;
    for (double rho = 0; rho <= 1.0; rho += 0.05) {
      const double dk1 = lens.k1 - truth.k1 * s2, dk2 = lens.k2 - truth.k2 * s2 * s2;
      worst = std::max(worst, lens.focal_px * rho * std::abs(dk1 * rho * rho + dk2 * std::pow(rho, 4)));
    }
    EXPECT_LT(worst, 0.3) << lens.camera;
    // The distortion centre is held at the image centre by default.
    EXPECT_EQ(lens.cx, (truth.width - 1) / 2.0);
    const double centre_error = std::hypot(lens.cx - truth.cx, lens.cy - truth.cy);
    std::printf("lens of camera %d: k1 %.5f (truth %.5f), k2 %.5f (truth %.5f), centre off by "
                "%.2f px (the image centre: %.2f px), radial error <= %.3f px\n",
                lens.camera, lens.k1, truth.k1 * s2, lens.k2, truth.k2 * s2 * s2, centre_error,
                std::hypot((truth.width - 1) / 2.0 - truth.cx, (truth.height - 1) / 2.0 - truth.cy),
                worst);
  }
  const Errors e = ExpectPoselessBounds(f, a);

  // With the centre estimated too it comes out near the principal point, a pixel or two off
  // the image centre. On frames this small the matches see it only to a couple of pixels
  // (measured: 1.9 and 2.3 px off), which costs them nothing; it must not wander off (its
  // prior's sigma is 8 px here).
  AlignOptions centred = Quiet();
  centred.lens_centre = true;
  const Alignment with_centre = AlignSurvey(input, centred).value();
  for (const AlignedLens& lens : with_centre.lenses) {
    const Camera& truth = f.survey.cameras[lens.camera];
    EXPECT_NE(lens.cx, (truth.width - 1) / 2.0);
    EXPECT_LT(std::hypot(lens.cx - truth.cx, lens.cy - truth.cy), 4.0) << lens.camera;
  }
  const Errors e_centre = RegistrationError(f, with_centre, true);
  EXPECT_LT(e_centre.median, 0.25);
  EXPECT_LT(e_centre.max, 1.5);

  AlignOptions fixed = Quiet();
  fixed.lens_terms = 0;
  const Alignment without = AlignSurvey(input, fixed).value();
  for (const AlignedLens& lens : without.lenses) {
    EXPECT_FALSE(lens.estimated);
    EXPECT_EQ(lens.k1, 0);
  }
  const Errors e_without = RegistrationError(f, without, true);
  std::printf("pose-less with the lens estimated: median %.3f px, max %.3f px; without: median "
              "%.3f px, max %.3f px\n",
              e.median, e.max, e_without.median, e_without.max);
  EXPECT_GT(e_without.median, 10 * e.median);
}

// The pose-less drop rounds never cut the match graph: with one cross-strip pair left joining
// the strips and that pair fitting badly (its points 12 px off), dropping it would leave the second
// strip with nothing holding it to the first; it stays, flagged by its residual.
TEST(SurveyAlignerTest, PoselessDropRoundsKeepTheOnlyLinkBetweenStrips) {
  SynthParams p = TinyParams(2, 6);
  p.k1 = p.k2 = 0;
  Fixture f = MakeFixture(p);
  SurveyMatches matches = TruthMatches(f, 0.3, 6);
  SurveyMatches kept;
  int link = -1;
  for (SurveyMatch& sm : matches.matches) {
    if (sm.pair.kind == PairKind::kCross) {
      if (link >= 0) continue;
      link = static_cast<int>(kept.matches.size());
      // Alternately 12 px left and right: no placement of the strip can absorb it.
      for (size_t k = 0; k < sm.match.pairs.size(); ++k) {
        sm.match.pairs[k].point_in_b += Eigen::Vector2d(k % 2 == 0 ? 12 : -12, 0);
      }
    }
    kept.matches.push_back(sm);
  }
  ASSERT_GE(link, 0);
  const Survey poseless = Poseless(f.survey);
  const AlignInput input{&poseless, &kept, {}, {}};
  const Alignment a = AlignSurvey(input, Quiet()).value();
  const PairResidual& r = a.pairs[static_cast<size_t>(link)];
  EXPECT_EQ(r.kind, PairKind::kCross);
  EXPECT_GT(r.rms_px, 3.0);  // above the drop limit, yet
  EXPECT_TRUE(r.used) << r.dropped;
  EXPECT_EQ(RegistrationError(f, a, true).placed, static_cast<int>(f.survey.images.size()));
}

// The folder form of a rig whose two cameras have the same image size but different lenses
// (k1 40% apart, principal points 19 px apart): with the layout CSV's camera column
// (io/folder_survey.cpp) each is a camera of its own, and the solve recovers each lens, k1
// and, with lens_centre, the distortion centre, near its own truth; without the column the
// two are one camera with one lens, which fits neither.
TEST(SurveyAlignerTest, PoselessFolderCameraColumnRecoversEachCamerasLens) {
  SynthParams p = TinyParams(2, 10);
  p.k1 = -0.08;
  p.k2 = 0.02;
  Fixture f = MakeFixture(p);
  ASSERT_EQ(f.survey.cameras.size(), 2u);
  // Matches are made with these lenses, so they are the truth from here on.
  for (int c = 0; c < 2; ++c) {
    Camera& cam = f.survey.cameras[c];
    cam.k1 = p.k1 * (c == 0 ? 0.8 : 1.2);
    cam.cx = (cam.width - 1) / 2.0 + (c == 0 ? 8 : -8);
    cam.cy = (cam.height - 1) / 2.0 + (c == 0 ? -5 : 5);
  }
  const SurveyMatches matches = TruthMatches(f, 0.3, 7, /*recorded=*/true);

  // The same images as a folder (pixels do not matter: matches come from the truth).
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "soffit_poseless_camera_column_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto write_layout = [&](const std::string& name, bool camera_column) {
    std::ofstream csv(dir / name);
    for (size_t i = 0; i < f.survey.images.size(); ++i) {
      const SurveyImage& im = f.survey.images[i];
      const Camera& cam = f.survey.cameras[im.camera];
      const std::string file = "i" + std::to_string(i) + ".pgm";
      if (!std::filesystem::exists(dir / file)) {
        std::ofstream(dir / file, std::ios::binary)
            << "P5\n"
            << cam.width << " " << cam.height << "\n255\n"
            << std::string(static_cast<size_t>(cam.width) * cam.height, '\x80');
      }
      // Without the column (strip, order) must be unique per image.
      csv << file << "," << im.strip << "," << (camera_column ? im.order : 2 * im.order + im.camera)
          << (camera_column ? "," + cam.id : std::string()) << "\n";
    }
  };
  write_layout("cameras.csv", true);
  write_layout("merged.csv", false);
  const Survey folder = LoadFolderSurvey(dir, 1, dir / "cameras.csv").value();
  const Survey merged = LoadFolderSurvey(dir, 1, dir / "merged.csv").value();
  std::filesystem::remove_all(dir);
  ASSERT_EQ(folder.cameras.size(), 2u);
  ASSERT_EQ(merged.cameras.size(), 1u);
  for (size_t i = 0; i < folder.images.size(); ++i) {
    ASSERT_EQ(folder.images[i].camera, f.survey.images[i].camera);
  }

  AlignOptions centred = Quiet();
  centred.lens_centre = true;
  const AlignInput input{&folder, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, centred).value();
  ASSERT_EQ(a.lenses.size(), 2u);
  for (const AlignedLens& lens : a.lenses) {
    const Camera& truth = f.survey.cameras[lens.camera];
    const double s2 = std::pow(lens.focal_px / truth.fx, 2);
    const double centre_error = std::hypot(lens.cx - truth.cx, lens.cy - truth.cy);
    std::printf("camera %d: k1 %.5f (truth %.5f), centre off by %.2f px\n", lens.camera, lens.k1,
                truth.k1 * s2, centre_error);
    EXPECT_TRUE(lens.estimated);
    // Within 5% of its own k1, where the two cameras' are 40% apart.
    EXPECT_NEAR(lens.k1, truth.k1 * s2, 0.05 * std::abs(truth.k1 * s2)) << lens.camera;
    // Within 3 px of its own centre, where the two are 19 px apart.
    EXPECT_LT(centre_error, 3.0) << lens.camera;
  }
  const Errors e = ExpectPoselessBounds(f, a);

  // One camera for both: its one lens is wrong for each (RegistrationError undistorts the
  // truth with each true camera, the solution with the one lens).
  const AlignInput merged_input{&merged, &matches, {}, {}};
  const Alignment m = AlignSurvey(merged_input, Quiet()).value();
  ASSERT_EQ(m.lenses.size(), 1u);
  const Errors e_merged = RegistrationError(f, m, true);
  std::printf(
      "registration median / max: %.3f / %.3f px with the camera column, %.3f / %.3f "
      "px with one merged camera\n",
      e.median, e.max, e_merged.median, e_merged.max);
  EXPECT_GT(e_merged.median, 4 * e.median);
}

// The pose-less chain (the start of the global solve) on distorted photos: each pair's
// homography is fitted to the recorded points, as the matcher fits it, so it carries the
// distortion as scale and perspective. Chained along a strip those compound; the aligner
// chains rigid motions fitted to the same points instead, which stay within pixels.
TEST(SurveyAlignerTest, PoselessChainOnDistortedPhotosDoesNotCompoundTheDistortion) {
  SynthParams p = TinyParams(1, 24);
  p.k1 = -0.08;
  p.k2 = 0.02;
  Fixture f = MakeFixture(p);
  SurveyMatches matches = TruthMatches(f, 0.0, 8, /*recorded=*/true);
  for (SurveyMatch& sm : matches.matches) {
    std::vector<Eigen::Vector2d> pa, pb;
    for (const PointPair& pp : sm.match.pairs)
      pa.push_back(pp.point_in_a), pb.push_back(pp.point_in_b);
    const HomographyFit fit = FitHomographyRansac(pb, pa, 1e3, 50, 0.99);
    ASSERT_TRUE(fit.ok);
    sm.match.a_from_b = fit.dst_from_src;
  }
  const Survey poseless = Poseless(f.survey);
  AlignOptions chain_only = Quiet();
  ASSERT_TRUE(chain_only.SetLevels("chain").ok());
  const AlignInput input{&poseless, &matches, {}, {}};
  const Alignment a = AlignSurvey(input, chain_only).value();
  const Errors rigid = RegistrationError(f, a, true);
  ASSERT_EQ(rigid.placed, static_cast<int>(f.survey.images.size()));

  // The same strip chained through the fitted homographies, camera 0's images in order.
  Alignment h = a;
  Eigen::Matrix3d canvas_from_last = Eigen::Matrix3d::Identity();
  int last = -1;
  for (AlignedImage& im : h.images) im.placed = false;
  for (size_t i = 0; i < f.survey.images.size(); ++i) {
    if (f.survey.images[i].camera != 0) continue;
    if (last >= 0) {
      const SurveyMatch* link = nullptr;
      for (const SurveyMatch& sm : matches.matches) {
        if (sm.pair.a == last && sm.pair.b == static_cast<int>(i)) link = &sm;
      }
      ASSERT_NE(link, nullptr);
      canvas_from_last = canvas_from_last * link->match.a_from_b;
    }
    h.images[i].canvas_from_image = canvas_from_last / canvas_from_last(2, 2);
    h.images[i].placed = true;
    last = static_cast<int>(i);
  }
  const Errors chained = RegistrationError(f, h, true);
  std::printf(
      "chain on distorted photos: median %.2f px, max %.2f px with rigid steps; median "
      "%.2f px, max %.2f px through the fitted homographies\n",
      rigid.median, rigid.max, chained.median, chained.max);
  EXPECT_LT(rigid.median, 10.0);
  EXPECT_GT(chained.median, 3 * rigid.median);
}

}  // namespace
}  // namespace soffit
