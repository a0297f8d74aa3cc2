// `soffit evaluate` as a bench script meets it: a tiny synthetic survey, alignments made from
// its truth (perfect, moved as a whole, one image off by 2 px, of another survey), the text
// summary, --json and --csv.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "engine/align/alignment_json.h"
#include "io/canvas.h"
#include "tests/support/cli.h"
#include "tools/synth/synth_truth.h"
#include "tools/synth/truth_alignment.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::Quoted;
using soffit::testing::RunSoffit;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;
using Json = nlohmann::json;

std::vector<std::vector<std::string>> ReadCsv(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    rows.push_back(cells);
  }
  return rows;
}

class EvaluateCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::path(::testing::TempDir()) /
            ("soffit_evaluate_command_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    survey_ = root_ / "survey";
    const auto r = RunSoffit("-q synth --preset tiny -o " + Quoted(survey_));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    Result<SynthTruth> truth = LoadSynthTruth(survey_);
    ASSERT_TRUE(truth.ok()) << truth.status().message();
    truth_ = new SynthTruth(std::move(truth).value());
  }
  static void TearDownTestSuite() {
    delete truth_;
    fs::remove_all(root_);
  }

  // What a perfect aligner would write: the truth's own canvas and homographies.
  static Alignment FromTruth() {
    Alignment a = AlignmentFromTruth(*truth_, (survey_ / "survey.json").string());
    a.survey_name = "tiny";
    return a;
  }

  // Applies `canvas_from_canvas` (canvas pixels) to every image, or to image `only`.
  static void Move(Alignment* a, const Eigen::Matrix3d& canvas_from_canvas, int only = -1) {
    for (AlignedImage& im : a->images) {
      if (only >= 0 && im.index != only) continue;
      const Eigen::Matrix3d h = canvas_from_canvas * im.canvas_from_image;
      im.canvas_from_image = h / h(2, 2);
    }
  }

  static fs::path Save(const Alignment& a, const std::string& name) {
    const fs::path p = root_ / name;
    EXPECT_TRUE(SaveAlignment(a, p).ok());
    return p;
  }

  static soffit::testing::CliResult Evaluate(const fs::path& alignment,
                                             const std::string& extra = "") {
    return RunSoffit("evaluate --truth " + Quoted(survey_) + " " + Quoted(alignment) + " " + extra);
  }

  static Json EvaluateJson(const fs::path& alignment, const std::string& extra = "") {
    const auto r = Evaluate(alignment, "--json " + extra);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    return Json::parse(r.out);
  }

  static fs::path root_;
  static fs::path survey_;
  static SynthTruth* truth_;
};

fs::path EvaluateCommandTest::root_;
fs::path EvaluateCommandTest::survey_;
SynthTruth* EvaluateCommandTest::truth_ = nullptr;

TEST_F(EvaluateCommandTest, TheTruthItselfScoresZero) {
  const fs::path file = Save(FromTruth(), "perfect.json");
  const Json j = EvaluateJson(file);
  const int n = static_cast<int>(truth_->images.size());
  EXPECT_EQ(j["images"]["total"], n);
  EXPECT_EQ(j["images"]["placed"], n);
  EXPECT_EQ(j["images"]["unplaced"], 0);
  EXPECT_EQ(j["grid"], 10);
  EXPECT_EQ(j["registration"]["points"], 100 * n);
  EXPECT_LT(j["absolute"]["max_px"].get<double>(), 1e-6);
  EXPECT_LT(j["registration"]["max_px"].get<double>(), 1e-6);
  EXPECT_LT(j["registration"]["max_mm"].get<double>(), 1e-6);
  EXPECT_EQ(j["registration"]["gauge"]["kind"], "rigid");
  EXPECT_NEAR(j["truth_gsd_mm"].get<double>(), truth_->canvas.gsd_m * 1000, 1e-12);
  EXPECT_EQ(j["per_image"].size(), static_cast<size_t>(n));
  EXPECT_LT(std::abs(j["drift"]["max_slope_px_per_100_frames"].get<double>()), 1e-6);

  // The text form ends with the one summary line bench logs grep for.
  const auto text = Evaluate(file, "--grid 4");
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_THAT(text.out, HasSubstr("images        " + std::to_string(n) + " of " +
                                  std::to_string(n) + " placed, 0 unplaced; 4x4 points"));
  EXPECT_THAT(text.out, HasSubstr("gauge         rigid (rotation + translation)"));
  const std::string last = text.out.substr(text.out.rfind('\n', text.out.size() - 2) + 1);
  EXPECT_THAT(last, MatchesRegex("registration: median [^ ]+ px, p95 [^ ]+ px, max [^ ]+ px \\(rms "
                                 "[^ ]+ px\\) over " +
                                 std::to_string(16 * n) +
                                 " points; drift max slope [^ ]+ px/100 frames\n"));
}

TEST_F(EvaluateCommandTest, MovingTheWholeMosaicRigidlyIsAbsoluteErrorOnly) {
  // 0.5 degrees about the canvas centre and a shift of tens of pixels: the best rigid fit must
  // undo it to far below a pixel, which only a true least-squares solution does.
  const double theta = DegToRad(0.5);
  const Eigen::Vector2d centre(truth_->canvas.width / 2.0, truth_->canvas.height / 2.0);
  Eigen::Matrix2d r;
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  Eigen::Matrix3d t = Eigen::Matrix3d::Identity();
  t.topLeftCorner<2, 2>() = r;
  t.topRightCorner<2, 1>() = centre - r * centre + Eigen::Vector2d(37.5, -12.25);
  Alignment a = FromTruth();
  Move(&a, t);
  // Also through the truth/ folder, the other form --truth takes.
  const auto out = RunSoffit("evaluate --json --truth " + Quoted(survey_ / "truth") + " " +
                             Quoted(Save(a, "moved.json")));
  ASSERT_EQ(out.exit_code, 0) << out.err;
  const Json j = Json::parse(out.out);
  EXPECT_GT(j["absolute"]["median_px"].get<double>(), 30);
  EXPECT_LT(j["registration"]["max_px"].get<double>(), 1e-6);
  EXPECT_NEAR(j["registration"]["gauge"]["rotation_deg"].get<double>(), -0.5, 1e-9);
  EXPECT_EQ(j["registration"]["gauge"]["scale"], 1.0);
}

TEST_F(EvaluateCommandTest, OneImageOffByTwoPixelsShowsInTheMaxAndItsCsvRow) {
  const int bad = 5;
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = 2.0 * std::cos(0.3);
  shift(1, 2) = 2.0 * std::sin(0.3);  // 2 px in a direction along neither axis
  Alignment a = FromTruth();
  Move(&a, shift, bad);
  const fs::path csv = root_ / "per_image.csv";
  const Json j = EvaluateJson(Save(a, "one_off.json"), "--csv " + Quoted(csv));
  const int n = static_cast<int>(truth_->images.size());
  // Absolute: exactly the 2 px. Registration: the rigid fit takes up a small share of it
  // (a translation and, the image being off-centre, a rotation) and spreads that over all.
  EXPECT_NEAR(j["absolute"]["max_px"].get<double>(), 2.0, 1e-6);
  const double max_px = j["registration"]["max_px"].get<double>();
  EXPECT_GT(max_px, 1.5);
  EXPECT_LT(max_px, 2.5);
  EXPECT_NEAR(j["registration"]["max_mm"].get<double>(), max_px * truth_->canvas.gsd_m * 1000,
              1e-9);

  const auto rows = ReadCsv(csv);
  ASSERT_EQ(rows.size(), static_cast<size_t>(n + 1));
  EXPECT_EQ(rows[0], (std::vector<std::string>{"index", "path", "strip", "order", "camera",
                                               "mean_px", "max_px"}));
  for (int i = 0; i < n; ++i) {
    const auto& row = rows[i + 1];
    ASSERT_EQ(row.size(), 7u) << i;
    const SynthImageTruth& t = truth_->images[i];
    EXPECT_EQ(row[0], std::to_string(i));
    EXPECT_EQ(row[1], t.path);
    EXPECT_EQ(row[2], std::to_string(t.strip));
    EXPECT_EQ(row[3], std::to_string(t.order));
    EXPECT_EQ(row[4], truth_->scene.layout.cameras()[t.camera].id);
    const double mean = std::stod(row[5]), max = std::stod(row[6]);
    if (i == bad) {
      EXPECT_NEAR(max, max_px, 1e-9);
      EXPECT_GT(mean, 1.5);
    } else {
      EXPECT_LT(max, 0.4) << i;  // only the share the fit spread
    }
  }
  EXPECT_EQ(j["per_image"][bad]["max_px"], max_px);
  // No temporary left next to the CSV.
  int entries = 0;
  for (const auto& e : fs::directory_iterator(root_)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
    ++entries;
  }
  EXPECT_GT(entries, 0);
}

TEST_F(EvaluateCommandTest, UnplacedImagesAreListed) {
  Alignment a = FromTruth();
  a.images[3].placed = false;
  a.images[3].reason = "no pair survived the solve";
  const fs::path file = Save(a, "unplaced.json");
  const fs::path csv = root_ / "unplaced.csv";
  const Json j = EvaluateJson(file, "--csv " + Quoted(csv));
  EXPECT_EQ(j["images"]["unplaced"], 1);
  ASSERT_EQ(j["unplaced"].size(), 1u);
  EXPECT_EQ(j["unplaced"][0]["index"], 3);
  EXPECT_EQ(j["unplaced"][0]["reason"], "no pair survived the solve");
  EXPECT_FALSE(j["per_image"][3]["placed"].get<bool>());
  const auto rows = ReadCsv(csv);
  ASSERT_GT(rows.size(), 4u);
  EXPECT_EQ(rows[4].size(), 7u);
  EXPECT_EQ(rows[4][5], "");  // no number that would read as a perfect image
  EXPECT_EQ(rows[4][6], "");

  const auto text = Evaluate(file);
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_THAT(text.out, HasSubstr("  unplaced    images[3] " + truth_->images[3].path +
                                  ": no pair survived the solve\n"));
}

TEST_F(EvaluateCommandTest, PoselessAlignmentSaysItsGaugeIsASimilarity) {
  Alignment a = FromTruth();
  a.posed = false;
  a.canvas.plane = Plane();
  a.canvas.plane.u_max = static_cast<double>(a.canvas.width);
  a.canvas.plane.v_max = static_cast<double>(a.canvas.height);
  a.canvas.gsd_m = 1.0;
  for (AlignedImage& im : a.images) {
    im.world_from_camera.reset();
    im.world_from_rig.reset();
  }
  const fs::path file = Save(a, "poseless.json");
  const Json j = EvaluateJson(file);
  EXPECT_FALSE(j["posed"].get<bool>());
  EXPECT_FALSE(j["absolute"]["meaningful"].get<bool>());
  EXPECT_EQ(j["registration"]["gauge"]["kind"], "similarity");
  EXPECT_LT(j["registration"]["max_px"].get<double>(), 1e-6);
  const auto text = Evaluate(file);
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_THAT(text.out, HasSubstr("gauge         similarity"));
  EXPECT_THAT(text.out, HasSubstr("(similarity gauge: pose-less alignment)\n"));
}

TEST_F(EvaluateCommandTest, AnAlignmentOfAnotherSurveyIsAnError) {
  Alignment a = FromTruth();
  a.images[2].path = "images/from_another_survey.jpg";
  const fs::path file = Save(a, "other.json");
  const auto r = Evaluate(file);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, "soffit: " + file.string() +
                       ": images[2].path: \"images/from_another_survey.jpg\", but image 2 of the "
                       "truth is \"" +
                       truth_->images[2].path + "\" (an alignment of another survey?)\n");
}

TEST_F(EvaluateCommandTest, BadInputIsOneLineAndExitCodeTwo) {
  const fs::path broken = root_ / "broken.json";
  Json j = Json::parse(AlignmentToJson(FromTruth()));
  j["images"][3]["canvas_from_image"].erase(8);
  std::ofstream(broken) << j.dump(1);
  auto r = Evaluate(broken);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "soffit: " + broken.string() +
                       ": images[3].canvas_from_image: expected 9 numbers, got 8\n");

  r = Evaluate(Save(FromTruth(), "grid.json"), "--grid 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "soffit: --grid: must be at least 2, got 1\n");

  r = RunSoffit("evaluate --truth " + Quoted(root_ / "nowhere") + " " +
                Quoted(root_ / "grid.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("nowhere"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1);
}

}  // namespace
}  // namespace soffit
