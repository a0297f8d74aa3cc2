// Photometric estimation on a synthetic survey against its truth (per-image gain and white
// balance, per-camera vignetting), an injected gain error, the stored file, and the cost
// functors' Jacobians.
#include "engine/render/photometric.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "engine/render/photometric_costs.h"
#include "engine/render/photometric_json.h"
#include "engine/render/srgb_transfer.h"
#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/synth/image_file_writer.h"
#include "tools/synth/synth_truth.h"
#include "tools/synth/truth_alignment.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::RunSoffit;

// The costs' autodiff Jacobians against central differences, entry by entry.
void ExpectGradientsMatch(const ceres::CostFunction& cost,
                          std::vector<std::vector<double>> values) {
  const int nr = cost.num_residuals();
  const std::vector<int32_t>& sizes = cost.parameter_block_sizes();
  ASSERT_EQ(sizes.size(), values.size());
  auto evaluate = [&](std::vector<double>* r, std::vector<std::vector<double>>* jac) {
    std::vector<const double*> ptrs;
    for (const auto& v : values) ptrs.push_back(v.data());
    r->assign(static_cast<size_t>(nr), 0);
    std::vector<double*> jptrs;
    if (jac != nullptr) {
      jac->clear();
      for (int32_t s : sizes) jac->emplace_back(static_cast<size_t>(nr) * s, 0.0);
      for (auto& j : *jac) jptrs.push_back(j.data());
    }
    ASSERT_TRUE(cost.Evaluate(ptrs.data(), r->data(), jac ? jptrs.data() : nullptr));
  };
  std::vector<double> r0;
  std::vector<std::vector<double>> analytic;
  evaluate(&r0, &analytic);
  int nonzero = 0;
  for (size_t b = 0; b < values.size(); ++b) {
    for (int k = 0; k < sizes[b]; ++k) {
      const double x = values[b][static_cast<size_t>(k)];
      const double h = 1e-6;
      std::vector<double> plus, minus;
      values[b][static_cast<size_t>(k)] = x + h;
      evaluate(&plus, nullptr);
      values[b][static_cast<size_t>(k)] = x - h;
      evaluate(&minus, nullptr);
      values[b][static_cast<size_t>(k)] = x;
      for (int r = 0; r < nr; ++r) {
        const double numeric =
            (plus[static_cast<size_t>(r)] - minus[static_cast<size_t>(r)]) / (2 * h);
        const double a = analytic[b][static_cast<size_t>(r) * sizes[b] + k];
        EXPECT_NEAR(a, numeric, 1e-6) << "block " << b << " parameter " << k << " residual " << r;
        nonzero += std::abs(a) > 1e-12;
      }
    }
  }
  EXPECT_GT(nonzero, 0);
}

TEST(PhotometricCostsTest, SameCameraRatioGradientsAndValue) {
  using photometric_internal::SameCameraRatioCost;
  std::unique_ptr<ceres::CostFunction> cost(
      SameCameraRatioCost::Create(Eigen::Vector3d(0.1, -0.05, 0.02), 0.3, 0.8));
  ExpectGradientsMatch(*cost, {{0.05, 0.01, -0.02}, {-0.03, 0.02, 0.0}, {-0.3, 0.05, -0.01}});
  // Gains and flat field that explain the observation exactly give a zero residual.
  const double b[3] = {-0.3, 0.05, -0.01};
  const double v =
      (0.3 * (b[0] + 0.3 * (b[1] + 0.3 * b[2]))) - (0.8 * (b[0] + 0.8 * (b[1] + 0.8 * b[2])));
  const double ga[3] = {0.1 - v, -0.05 - v, 0.02 - v}, gb[3] = {0, 0, 0};
  const double* params[3] = {ga, gb, b};
  double r[3];
  ASSERT_TRUE(cost->Evaluate(params, r, nullptr));
  for (double x : r) EXPECT_NEAR(x, 0, 1e-15);
}

TEST(PhotometricCostsTest, CrossCameraRatioGradients) {
  using photometric_internal::CrossCameraRatioCost;
  std::unique_ptr<ceres::CostFunction> cost(
      CrossCameraRatioCost::Create(Eigen::Vector3d(0.02, 0.03, -0.01), 0.5, 0.1));
  ExpectGradientsMatch(
      *cost, {{0.05, 0.01, -0.02}, {-0.03, 0.02, 0.0}, {-0.3, 0.05, -0.01}, {-0.2, 0.02, 0.03}});
}

// The warper's table of 1 / V against the model, over a frame with an off-centre principal
// point and a fall-off stronger than real lenses (V = 0.45 at the corners).
TEST(InverseFalloffTableTest, MatchesTheModelOverTheFrame) {
  Camera cam;
  cam.width = 2000;
  cam.height = 1500;
  cam.cx = 1130;
  cam.cy = 690;
  VignettingModel model;
  model.log_coeffs = {-0.6, -0.15, -0.05};
  const InverseFalloffTable table(model, cam);
  double worst = 0;
  for (double y = -0.5; y <= cam.height - 0.5; y += 7.3) {
    for (double x = -0.5; x <= cam.width - 0.5; x += 5.9) {
      const double r2 = NormalisedRadius2(cam, x, y);
      const double want = 1.0 / model.Attenuation(r2);
      worst = std::max(worst, std::abs(table.At(r2) - want) / want);
    }
  }
  EXPECT_LT(worst, 1e-6);
  const double corner = NormalisedRadius2(cam, -0.5, -0.5);
  EXPECT_NEAR(table.At(corner), 1.0 / model.Attenuation(corner), 1e-5);
}

TEST(PhotometricCostsTest, ZeroPriorGradients) {
  std::unique_ptr<ceres::CostFunction> cost(photometric_internal::ZeroPriorCost::Create(0.5));
  ExpectGradientsMatch(*cost, {{0.1, -0.2, 0.3}});
}

class PhotometricTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ =
        fs::path(::testing::TempDir()) / ("soffit_photometric_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    // PNG, so that the injected gain error below is the only change to the pixels.
    const auto r =
        RunSoffit("-q synth --preset tiny --format png -o '" + (root_ / "survey").string() + "'");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    truth_ = new SynthTruth(LoadSynthTruth(root_ / "survey").value());
  }
  static void TearDownTestSuite() {
    delete truth_;
    fs::remove_all(root_);
  }

  struct Run {
    Survey survey;
    Alignment alignment;
    std::vector<fs::path> files;
    std::unique_ptr<FootprintIndex> index;
    std::unique_ptr<ImageReader> reader;
    PhotometricInputs inputs() const {
      return {&alignment, &survey.cameras, &files, index.get(), reader.get()};
    }
  };

  static std::unique_ptr<Run> Open(const fs::path& dir) {
    auto run = std::make_unique<Run>();
    run->survey = LoadSurvey(dir / "survey.json").value();
    run->alignment = AlignmentFromTruth(*truth_);
    for (const SurveyImage& im : run->survey.images) run->files.push_back(im.file);
    run->index = std::make_unique<FootprintIndex>(
        FootprintIndex::Build(run->alignment, run->survey.cameras).value());
    run->reader = std::make_unique<ImageReader>();
    return run;
  }

  // The truth's per-image, per-channel gain (exposure x white balance), each channel divided
  // by its geometric mean over the images: the part an estimate can know.
  static std::vector<Eigen::Vector3d> Normalised(std::vector<Eigen::Vector3d> g) {
    Eigen::Vector3d log_mean = Eigen::Vector3d::Zero();
    for (const auto& v : g) log_mean += v.array().log().matrix();
    log_mean /= static_cast<double>(g.size());
    for (auto& v : g) v = (v.array() / log_mean.array().exp()).matrix();
    return g;
  }
  static std::vector<Eigen::Vector3d> TrueGains() {
    std::vector<Eigen::Vector3d> g;
    for (const SynthImageTruth& t : truth_->images) g.push_back(t.gain * t.white_balance);
    return g;
  }

  static fs::path root_;
  static SynthTruth* truth_;
};

fs::path PhotometricTest::root_;
SynthTruth* PhotometricTest::truth_ = nullptr;

TEST_F(PhotometricTest, GainsMatchTheTruthWithinTwoPercent) {
  const auto run = Open(root_ / "survey");
  PhotometricSummary summary;
  const PhotometricModel m = EstimatePhotometric(run->inputs(), {}, &summary).value();
  EXPECT_EQ(summary.images, static_cast<int>(truth_->images.size()));
  EXPECT_EQ(summary.images_unconstrained, 0);
  EXPECT_GT(summary.pairs, 10);
  EXPECT_LT(summary.rms_after, 0.5 * summary.rms_before);
  // The geometric mean of the estimated gains is 1 per channel (the gauge).
  Eigen::Vector3d log_mean = Eigen::Vector3d::Zero();
  for (const auto& g : m.gains) log_mean += g.array().log().matrix();
  EXPECT_LT((log_mean / m.gains.size()).norm(), 1e-4);
  const auto want = Normalised(TrueGains());
  double worst = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(m.gains[i][c] / want[i][c] - 1));
  }
  std::printf(
      "photometric: %d pairs, %lld points, log-ratio rms %.4f -> %.4f; worst gain error "
      "%.2f%%\n",
      summary.pairs, static_cast<long long>(summary.points), summary.rms_before, summary.rms_after,
      100 * worst);
  EXPECT_LT(worst, 0.02);
}

// A memory budget caps the overlap points in all (PhotometricOptions::max_points): each pair
// then gets fewer, the problem shrinks accordingly, and the gains stay near the truth. A cap
// that does not bind changes neither the model nor its fingerprint.
TEST_F(PhotometricTest, APointCapShrinksTheProblemAndKeepsTheGains) {
  const auto run = Open(root_ / "survey");
  PhotometricSummary full;
  EstimatePhotometric(run->inputs(), {}, &full).value();
  PhotometricOptions capped;
  capped.max_points = full.points / 4;
  PhotometricSummary small;
  const PhotometricModel m = EstimatePhotometric(run->inputs(), capped, &small).value();
  EXPECT_LT(small.points, full.points / 2);
  EXPECT_LT(small.points_per_pair, capped.max_points_per_pair);
  const auto want = Normalised(TrueGains());
  double worst = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(m.gains[i][c] / want[i][c] - 1));
  }
  EXPECT_LT(worst, 0.03);
  EXPECT_NE(PhotometricFingerprint(run->inputs(), capped), PhotometricFingerprint(run->inputs(), {}));
  PhotometricOptions loose;
  loose.max_points = full.points * 1000;
  EXPECT_EQ(PhotometricFingerprint(run->inputs(), loose), PhotometricFingerprint(run->inputs(), {}));
}

TEST_F(PhotometricTest, AVignettedCameraIsFlattened) {
  const auto run = Open(root_ / "survey");
  const PhotometricModel m = EstimatePhotometric(run->inputs(), {}).value();
  ASSERT_EQ(m.cameras.size(), run->survey.cameras.size());
  for (size_t c = 0; c < m.cameras.size(); ++c) {
    double a = -1;
    for (const SynthImageTruth& t : truth_->images) {
      if (t.camera == static_cast<int>(c)) a = t.vignetting;
    }
    ASSERT_GT(a, 0.1) << "the synthetic cameras are vignetted";
    double worst = 0;
    for (double r = 0; r <= 1.0001; r += 0.05) {
      const double want = 1 - a * r * r;
      worst = std::max(worst, std::abs(m.cameras[c].Attenuation(r * r) / want - 1));
    }
    std::printf("camera %zu: corner fall-off %.3f (truth %.3f), worst flat-field error %.2f%%\n", c,
                1 - m.cameras[c].Attenuation(1.0), a, 100 * worst);
    EXPECT_LT(worst, 0.02) << "camera " << c;
  }
}

TEST_F(PhotometricTest, AnImageWithAKnownGainErrorIsCorrected) {
  const fs::path dir = root_ / "darkened";
  fs::remove_all(dir);
  fs::copy(root_ / "survey", dir, fs::copy_options::recursive);
  // Image 4 recorded at 0.8x the light it truly got (in linear light, as an exposure is).
  const int k = 4;
  const double factor = 0.8;
  const fs::path file = dir / truth_->images[k].path;
  const Raster8 img = ReadImageFile(file).value();
  {
    auto w = ImageFileWriter::Open(file, img.width, img.height, 3).value();
    std::vector<uint8_t> row(static_cast<size_t>(img.width) * 3);
    for (int y = 0; y < img.height; ++y) {
      for (int i = 0; i < img.width * 3; ++i) {
        const double lin = SrgbDecode(img.row(y)[i] / 255.0) * factor;
        row[static_cast<size_t>(i)] = static_cast<uint8_t>(std::lround(255 * SrgbEncode(lin)));
      }
      ASSERT_TRUE(w->WriteRow(y, row.data()).ok());
    }
    ASSERT_TRUE(w->Commit().ok());
  }
  const auto run = Open(dir);
  const PhotometricModel m = EstimatePhotometric(run->inputs(), {}).value();
  std::vector<Eigen::Vector3d> truth = TrueGains();
  truth[k] *= factor;
  const auto want = Normalised(truth);
  const auto plain = Normalised(TrueGains());
  for (int c = 0; c < 3; ++c) {
    // Relative to the others, the estimate sees the 20% drop, to within 2%...
    EXPECT_NEAR(m.gains[k][c] / want[k][c], 1.0, 0.02) << "channel " << c;
    // ...which the unmodified truth does not explain.
    EXPECT_GT(std::abs(m.gains[k][c] / plain[k][c] - 1), 0.15) << "channel " << c;
  }
}

TEST_F(PhotometricTest, TheModelDoesNotDependOnTheThreadCount) {
  const auto run = Open(root_ / "survey");
  PhotometricModel one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = EstimatePhotometric(run->inputs(), {}).value();
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = EstimatePhotometric(run->inputs(), {}).value();
  }
  for (size_t i = 0; i < one.gains.size(); ++i) EXPECT_EQ(one.gains[i], two.gains[i]) << i;
  for (size_t c = 0; c < one.cameras.size(); ++c) {
    EXPECT_EQ(one.cameras[c].log_coeffs, two.cameras[c].log_coeffs) << c;
  }
}

TEST_F(PhotometricTest, VignettingAndGainsCanEachBeLeftOut) {
  const auto run = Open(root_ / "survey");
  PhotometricOptions o;
  o.estimate_vignetting = false;
  const PhotometricModel gains_only = EstimatePhotometric(run->inputs(), o).value();
  for (const VignettingModel& v : gains_only.cameras) EXPECT_EQ(v.Attenuation(1.0), 1.0);
  o.estimate_vignetting = true;
  o.estimate_gains = false;
  const PhotometricModel flat_only = EstimatePhotometric(run->inputs(), o).value();
  for (const Eigen::Vector3d& g : flat_only.gains) EXPECT_EQ(g, Eigen::Vector3d::Ones());
  EXPECT_LT(flat_only.cameras[0].Attenuation(1.0), 0.9);
}

TEST_F(PhotometricTest, TheModelRoundTripsAndItsFingerprintFollowsTheInputs) {
  const auto run = Open(root_ / "survey");
  StoredPhotometric stored;
  stored.model = EstimatePhotometric(run->inputs(), {}, &stored.summary).value();
  stored.fingerprint = PhotometricFingerprint(run->inputs(), {});
  const fs::path file = root_ / "model.photometric.json";
  ASSERT_TRUE(SavePhotometric(stored, run->alignment, run->survey.cameras, file).ok());
  const int n = static_cast<int>(run->alignment.images.size());
  const int cams = static_cast<int>(run->survey.cameras.size());
  const StoredPhotometric back = LoadPhotometric(file, n, cams).value();
  EXPECT_EQ(back.fingerprint, stored.fingerprint);
  for (int i = 0; i < n; ++i) EXPECT_EQ(back.model.gains[i], stored.model.gains[i]);
  for (int c = 0; c < cams; ++c) {
    EXPECT_EQ(back.model.cameras[c].log_coeffs, stored.model.cameras[c].log_coeffs);
  }
  EXPECT_EQ(back.summary.points, stored.summary.points);

  // Another alignment, other options, or an image file rewritten: another fingerprint.
  Run moved;
  moved.survey = run->survey;
  moved.alignment = run->alignment;
  moved.alignment.images[0].canvas_from_image(0, 2) += 0.5;
  moved.files = run->files;
  EXPECT_NE(PhotometricFingerprint(
                {&moved.alignment, &moved.survey.cameras, &moved.files, nullptr, nullptr}, {}),
            stored.fingerprint);
  PhotometricOptions other;
  other.thumbnail_cells = 32;
  EXPECT_NE(PhotometricFingerprint(run->inputs(), other), stored.fingerprint);
  fs::last_write_time(run->files[1], fs::last_write_time(run->files[1]) + std::chrono::seconds(5));
  EXPECT_NE(PhotometricFingerprint(run->inputs(), {}), stored.fingerprint);

  // A file of another survey's shape, or a broken field, is refused by name.
  const auto wrong = LoadPhotometric(file, n + 1, cams);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("images: expected"), std::string::npos)
      << wrong.status().message();
  const auto bad = ParsePhotometric(
      R"({"format":"soffit-photometric","version":1,"fingerprint":"x","cameras":[{"vignetting":[0,0]}],"images":[]})",
      "p.json", 0, 1);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "p.json: cameras[0].vignetting: expected 3 numbers");
}

}  // namespace
}  // namespace soffit
