// alignment.json: every field survives a save and a load bit for bit, broken files are
// rejected with one line naming the field, and saving is atomic.
#include "engine/align/alignment_json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "io/pose.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;
using Json = nlohmann::json;

// Numbers chosen to need all 17 significant digits, so a writer that rounds fails.
Pose OddPose(double k) {
  return Pose::FromRpyDeg({0.1 * k + 1.0 / 3.0, -2.0 / 7.0 * k, 1.2345678901234567 + k},
                          {0.3 * k + 1e-3 / 3.0, -0.7 / (k + 1.0), 179.0 / (k + 2.0)});
}

Eigen::Matrix3d OddHomography(double k) {
  Eigen::Matrix3d h;
  h << 0.9876543210987654 + k, 0.012345678901234567, 1234.5678901234567 * (k + 1),
      -0.011111111111111112, 1.0000000000000002 - k / 1e3, -98765.43210987654 / (k + 1), 1e-7 / 3.0,
      -2e-8 / 7.0, 1.0;
  return h;
}

Alignment PosedAlignment() {
  Alignment a;
  a.survey_name = "span-3 \"north\"";
  a.survey_manifest = "surveys/span3/survey.json";
  a.posed = true;
  a.levels = {"group", "strip", "global"};
  a.canvas.plane.id = "soffit";
  a.canvas.plane.origin = {0.1, -0.2, 2.0000000000000004};
  a.canvas.plane.u_axis = {1, 0, 0};
  a.canvas.plane.v_axis = {0, 1, 0};
  a.canvas.plane.u_min = -0.51234567890123456;
  a.canvas.plane.u_max = 12.512345678901234;
  a.canvas.plane.v_min = -1.0 / 3.0;
  a.canvas.plane.v_max = 2.0 / 3.0;
  a.canvas.gsd_m = 0.0005 / 3.0;
  a.canvas.width = 78123456789;
  a.canvas.height = 6000001;
  for (int i = 0; i < 5; ++i) {
    AlignedImage im;
    im.index = i;
    im.path = "images/s0" + std::to_string(i / 2) + "_f00" + std::to_string(i) + "_c" +
              std::to_string(i % 2) + ".jpg";
    im.camera = i % 2;
    im.strip = i / 2;
    im.order = i % 3;
    im.placed = i != 4;
    if (!im.placed) im.reason = "no pair survived the solve";
    if (im.placed) {
      im.world_from_camera = OddPose(i);
      im.world_from_rig = OddPose(i + 0.5);
      im.canvas_from_image = OddHomography(i);
    }
    a.images.push_back(im);
  }
  // Image 4 is unplaced but posed: its rough pose is kept.
  a.images[4].world_from_rig = OddPose(7);
  a.pairs.push_back({0, 1, PairKind::kRig, 412, 0.87654321098765432, true, "", 0.12345678901234568,
                     0.1, 0.98765432109876543, 0.031250000000000007});
  a.pairs.push_back({0, 2, PairKind::kAlong, 17, 1.0 / 3.0, false, "residual 14 px after solve",
                     14.000000000000002, 12.5, 40.0 / 3.0, 0});
  a.pairs.push_back({1, 3, PairKind::kCross, 0, 0, false, "matcher found no overlap", 0, 0, 0, 0});
  a.dropped.push_back({"image 4 (images/s02_f004_c0.jpg)", "no pair survived the solve"});
  a.dropped.push_back({"pair 0-2", "residual 14 px after solve"});
  a.solver.push_back({"group", 3, 15, 1200, 7, 1234.5678901234567, 0.012345678901234567, 0.1 / 3.0,
                      "Function tolerance reached."});
  a.solver.push_back({"global", 1, 10, 900, 23, 1e-300 * 3.0, 1e-310, 2.0 / 3.0, ""});
  a.loop_closures = 3;
  a.seconds = 12.345678901234567;
  return a;
}

Alignment PoselessAlignment() {
  Alignment a = PosedAlignment();
  a.posed = false;
  for (AlignedImage& im : a.images) {
    im.world_from_camera.reset();
    im.world_from_rig.reset();
  }
  // The lenses a pose-less solve estimated (format version 2), numbers needing 17 digits.
  a.lenses.push_back({0, 1802.7756377319947, 1499.5, 999.5, -0.045123456789012345,
                      0.0061234567890123457, true});
  a.lenses.push_back({1, 1250.0000000000002, 999.5000000000001, 749.5, 1.0 / 3.0 * 1e-3, 0,
                      false});
  return a;
}

void ExpectSamePose(const std::optional<Pose>& a, const std::optional<Pose>& b,
                    const std::string& what) {
  ASSERT_EQ(a.has_value(), b.has_value()) << what;
  if (!a) return;
  for (int k = 0; k < 9; ++k)
    EXPECT_EQ(a->rotation(k / 3, k % 3), b->rotation(k / 3, k % 3)) << what;
  for (int k = 0; k < 3; ++k) EXPECT_EQ(a->position[k], b->position[k]) << what;
}

void ExpectSame(const Alignment& a, const Alignment& b) {
  EXPECT_EQ(a.survey_name, b.survey_name);
  EXPECT_EQ(a.survey_manifest, b.survey_manifest);
  EXPECT_EQ(a.posed, b.posed);
  EXPECT_EQ(a.levels, b.levels);
  const Plane &pa = a.canvas.plane, &pb = b.canvas.plane;
  EXPECT_EQ(pa.id, pb.id);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(pa.origin[k], pb.origin[k]);
    EXPECT_EQ(pa.u_axis[k], pb.u_axis[k]);
    EXPECT_EQ(pa.v_axis[k], pb.v_axis[k]);
  }
  EXPECT_EQ(pa.u_min, pb.u_min);
  EXPECT_EQ(pa.u_max, pb.u_max);
  EXPECT_EQ(pa.v_min, pb.v_min);
  EXPECT_EQ(pa.v_max, pb.v_max);
  EXPECT_EQ(a.canvas.gsd_m, b.canvas.gsd_m);
  EXPECT_EQ(a.canvas.width, b.canvas.width);
  EXPECT_EQ(a.canvas.height, b.canvas.height);
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    const AlignedImage &x = a.images[i], &y = b.images[i];
    const std::string what = "images[" + std::to_string(i) + "]";
    EXPECT_EQ(x.index, y.index) << what;
    EXPECT_EQ(x.path, y.path) << what;
    EXPECT_EQ(x.camera, y.camera) << what;
    EXPECT_EQ(x.strip, y.strip) << what;
    EXPECT_EQ(x.order, y.order) << what;
    EXPECT_EQ(x.placed, y.placed) << what;
    EXPECT_EQ(x.reason, y.reason) << what;
    ExpectSamePose(x.world_from_camera, y.world_from_camera, what + ".world_from_camera");
    ExpectSamePose(x.world_from_rig, y.world_from_rig, what + ".world_from_rig");
    for (int k = 0; k < 9; ++k) {
      EXPECT_EQ(x.canvas_from_image(k / 3, k % 3), y.canvas_from_image(k / 3, k % 3)) << what;
    }
  }
  ASSERT_EQ(a.pairs.size(), b.pairs.size());
  for (size_t i = 0; i < a.pairs.size(); ++i) {
    const PairResidual &x = a.pairs[i], &y = b.pairs[i];
    EXPECT_EQ(x.a, y.a);
    EXPECT_EQ(x.b, y.b);
    EXPECT_EQ(x.kind, y.kind);
    EXPECT_EQ(x.matches, y.matches);
    EXPECT_EQ(x.inlier_ratio, y.inlier_ratio);
    EXPECT_EQ(x.used, y.used);
    EXPECT_EQ(x.dropped, y.dropped);
    EXPECT_EQ(x.rms_px, y.rms_px);
    EXPECT_EQ(x.median_px, y.median_px);
    EXPECT_EQ(x.max_px, y.max_px);
    EXPECT_EQ(x.weight, y.weight);
  }
  ASSERT_EQ(a.dropped.size(), b.dropped.size());
  for (size_t i = 0; i < a.dropped.size(); ++i) {
    EXPECT_EQ(a.dropped[i].what, b.dropped[i].what);
    EXPECT_EQ(a.dropped[i].reason, b.dropped[i].reason);
  }
  ASSERT_EQ(a.solver.size(), b.solver.size());
  for (size_t i = 0; i < a.solver.size(); ++i) {
    const SolverSummary &x = a.solver[i], &y = b.solver[i];
    EXPECT_EQ(x.level, y.level);
    EXPECT_EQ(x.problems, y.problems);
    EXPECT_EQ(x.parameter_blocks, y.parameter_blocks);
    EXPECT_EQ(x.residuals, y.residuals);
    EXPECT_EQ(x.iterations, y.iterations);
    EXPECT_EQ(x.initial_cost, y.initial_cost);
    EXPECT_EQ(x.final_cost, y.final_cost);
    EXPECT_EQ(x.seconds, y.seconds);
    EXPECT_EQ(x.termination, y.termination);
  }
  ASSERT_EQ(a.lenses.size(), b.lenses.size());
  for (size_t i = 0; i < a.lenses.size(); ++i) {
    const AlignedLens &x = a.lenses[i], &y = b.lenses[i];
    EXPECT_EQ(x.camera, y.camera);
    EXPECT_EQ(x.focal_px, y.focal_px);
    EXPECT_EQ(x.cx, y.cx);
    EXPECT_EQ(x.cy, y.cy);
    EXPECT_EQ(x.k1, y.k1);
    EXPECT_EQ(x.k2, y.k2);
    EXPECT_EQ(x.estimated, y.estimated);
  }
  EXPECT_EQ(a.loop_closures, b.loop_closures);
  EXPECT_EQ(a.seconds, b.seconds);
}

class AlignmentJsonTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("soffit_alignment_json_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The error of parsing the good posed alignment after `edit` has been applied to its JSON.
  static std::string ErrorAfter(const std::function<void(Json&)>& edit) {
    Json j = Json::parse(AlignmentToJson(PosedAlignment()));
    edit(j);
    const Result<Alignment> r = ParseAlignment(j.dump(1), "alignment.json");
    if (r.ok()) return "(parsed fine)";
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
    EXPECT_EQ(r.status().message().find('\n'), std::string::npos) << r.status().message();
    return r.status().message();
  }

  std::vector<std::string> Entries() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename());
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
};

TEST_F(AlignmentJsonTest, EveryFieldRoundTripsExactly) {
  for (const Alignment& original : {PosedAlignment(), PoselessAlignment()}) {
    const fs::path file = dir_ / "alignment.json";
    ASSERT_TRUE(SaveAlignment(original, file).ok());
    const Result<Alignment> loaded = LoadAlignment(file);
    ASSERT_TRUE(loaded.ok()) << loaded.status().message();
    ExpectSame(original, *loaded);
    // A second generation is byte-identical: nothing drifts on repeated saves.
    EXPECT_EQ(AlignmentToJson(*loaded), AlignmentToJson(original));
  }
}

// Files written before the pair weights have none: a used pair counted fully, an unused one
// not at all.
TEST_F(AlignmentJsonTest, PairWeightsDefaultToHowEarlierSolvesCountedThem) {
  Json j = Json::parse(AlignmentToJson(PosedAlignment()));
  for (Json& p : j["pairs"]) p.erase("weight");
  const Result<Alignment> r = ParseAlignment(j.dump(1), "alignment.json");
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->pairs.size(), 3u);
  EXPECT_EQ(r->pairs[0].weight, 1.0);  // used
  EXPECT_EQ(r->pairs[1].weight, 0.0);  // dropped
}

TEST_F(AlignmentJsonTest, WritesFormatVersionAndReadableAngles) {
  const Json j = Json::parse(AlignmentToJson(PosedAlignment()));
  EXPECT_EQ(j["format"], "soffit-alignment");
  EXPECT_EQ(j["version"], kAlignmentFormatVersion);
  const Json& pose = j["images"][1]["world_from_camera"];
  ASSERT_TRUE(pose.contains("rpy_deg"));
  const Eigen::Vector3d rpy(pose["rpy_deg"][0], pose["rpy_deg"][1], pose["rpy_deg"][2]);
  EXPECT_LT((RotationFromRpyDeg(rpy) - OddPose(1).rotation).norm(), 1e-12);
  EXPECT_EQ(j["images"][1]["canvas_from_image"].size(), 9u);
  EXPECT_EQ(j["images"][1]["canvas_from_image"][2], OddHomography(1)(0, 2));  // row-major
  EXPECT_FALSE(j["images"][4].contains("canvas_from_image"));                 // unplaced
}

TEST_F(AlignmentJsonTest, PosesNearGimbalLockStillReadBack) {
  // Near pitch ±90 degrees roll/pitch/yaw lose precision (and at it, roll and yaw merge); the
  // writer must never write angles that its reader then rejects as disagreeing.
  int without_angles = 0;
  for (double pitch : {90.0, -90.0, 89.99999999999, -89.9999999, 89.9}) {
    for (double roll : {0.0, 30.0, -170.0}) {
      for (double tilt : {1e-9, 1e-4}) {
        Alignment a = PosedAlignment();
        // Off the rpy grid: a rotation that did not come from angles.
        a.images[0].world_from_camera->rotation =
            RotationFromRpyDeg({roll, pitch, 40.0}) *
            Eigen::AngleAxisd(tilt, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
        const std::string text = AlignmentToJson(a);
        const Result<Alignment> loaded = ParseAlignment(text, "alignment.json");
        ASSERT_TRUE(loaded.ok()) << "pitch " << pitch << " roll " << roll << ": "
                                 << loaded.status().message();
        ExpectSame(a, *loaded);
        if (!Json::parse(text)["images"][0]["world_from_camera"].contains("rpy_deg")) {
          ++without_angles;
        }
      }
    }
  }
  // Some of these are beyond what RpyDegFromRotation recovers: the writer left their angles out.
  EXPECT_GT(without_angles, 0);
}

TEST_F(AlignmentJsonTest, AcceptsAHandWrittenMinimalFileWithAnglesOnly) {
  const std::string text = R"({
    "format": "soffit-alignment", "version": 1, "posed": true,
    "canvas": {"plane": {"origin": [0, 0, 2], "u_axis": [1, 0, 0], "v_axis": [0, 1, 0],
                         "extent": {"u": [0, 1], "v": [0, 0.5]}},
               "gsd_m": 0.001, "width": 1000, "height": 500},
    "images": [
      {"index": 0, "path": "a.jpg", "camera": 0, "strip": 0, "order": 0, "placed": true,
       "world_from_camera": {"position": [0.5, 0.25, 0], "rpy_deg": [1, 2, 3]},
       "world_from_rig": {"position": [0.5, 0.25, 0], "rpy_deg": [0, 0, 0]},
       "canvas_from_image": [1, 0, 10, 0, 1, 20, 0, 0, 1]},
      {"index": 1, "path": "b.jpg", "camera": 0, "strip": 0, "order": 1, "placed": false,
       "reason": "blurred"}
    ]})";
  const Result<Alignment> r = ParseAlignment(text, "alignment.json");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_LT((r->images[0].world_from_camera->rotation - RotationFromRpyDeg({1, 2, 3})).norm(),
            1e-15);
  EXPECT_EQ(r->images[0].canvas_from_image(1, 2), 20);
  EXPECT_FALSE(r->images[1].placed);
  EXPECT_EQ(r->images[1].reason, "blurred");
  EXPECT_TRUE(r->pairs.empty());
  EXPECT_TRUE(r->solver.empty());
  EXPECT_EQ(r->canvas.plane.v_max, 0.5);
}

TEST_F(AlignmentJsonTest, TheDocumentedExampleLoads) {
  std::ifstream in(fs::path(SOFFIT_SOURCE_DIR) / "docs" / "alignment-format.md");
  std::stringstream doc;
  doc << in.rdbuf();
  const std::string text = doc.str();
  const size_t begin = text.find("```json\n");
  ASSERT_NE(begin, std::string::npos);
  const size_t end = text.find("```", begin + 8);
  const Result<Alignment> r =
      ParseAlignment(text.substr(begin + 8, end - begin - 8), "alignment-format.md");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->images.size(), 3u);
  EXPECT_FALSE(r->images[1].placed);
  EXPECT_EQ(r->pairs[1].kind, PairKind::kRig);
}

TEST_F(AlignmentJsonTest, BrokenFilesNameTheField) {
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][3]["canvas_from_image"].erase(8); }),
            "alignment.json: images[3].canvas_from_image: expected 9 numbers, got 8");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["format"] = "soffit-survey"; }),
            "alignment.json: format: expected \"soffit-alignment\", got \"soffit-survey\"");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["version"] = 3; }),
            "alignment.json: version: unsupported version 3 (this soffit reads version 2)");
  EXPECT_EQ(ErrorAfter([](Json& j) {
              j["lenses"] = Json::array({{{"camera", 0}, {"focal_px", 1800.0}, {"cx", 1499.5},
                                          {"cy", 999.5}, {"k1", -0.04}}});
            }),
            "alignment.json: lenses[0]: a posed alignment uses the survey's calibrated cameras");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][2].erase("placed"); }),
            "alignment.json: images[2].placed: missing required field");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][0].erase("canvas_from_image"); }),
            "alignment.json: images[0].canvas_from_image: missing required field");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][1]["canvas_from_image"][4] = "NaN"; }),
            "alignment.json: images[1].canvas_from_image[4]: expected a finite number, got NaN");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["pairs"][0]["kind"] = "diagonal"; }),
            "alignment.json: pairs[0].kind: unknown pair kind \"diagonal\" (expected along, rig "
            "or cross)");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["pairs"][1]["b"] = 5; }),
            "alignment.json: pairs[1].b: image 5 does not exist (5 images)");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["pairs"][0]["weight"] = 1.5; }),
            "alignment.json: pairs[0].weight: must be in [0, 1], got 1.5");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][4].erase("reason"); }),
            "alignment.json: images[4].reason: an unplaced image needs a reason");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][2]["index"] = 7; }),
            "alignment.json: images[2].index: expected 2 (images are in survey order), got 7");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["posed"] = false; }),
            "alignment.json: images[0].world_from_camera: given, but the alignment is not posed");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][1].erase("world_from_rig"); }),
            "alignment.json: images[1].world_from_rig: missing for a placed image of a posed "
            "alignment");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["canvas"]["gsd_m"] = -0.001; }),
            "alignment.json: canvas.gsd_m: must be positive, got -0.001");
  EXPECT_EQ(ErrorAfter([](Json& j) {
              j["canvas"]["plane"]["u_axis"] = {2, 0, 0};
            }),
            "alignment.json: canvas.plane.u_axis: not a unit vector (length 2)");
  EXPECT_EQ(ErrorAfter([](Json& j) {
              Json& r = j["images"][2]["world_from_camera"]["rotation"];
              for (auto& x : r) x = 2 * x.get<double>();
            }),
            "alignment.json: images[2].world_from_camera.rotation: not a rotation matrix (R^T R "
            "differs from the identity by 5.19615)");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][0]["canvas_from_image"][8] = 2.0; }),
            "alignment.json: images[0].canvas_from_image: not normalised (the last element must "
            "be 1, got 2)");
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][0]["world_from_rig"]["rpy_deg"][2] = 10.0; }),
              StartsWith("alignment.json: images[0].world_from_rig.rpy_deg: disagrees with "
                         "rotation by "));
  EXPECT_EQ(ErrorAfter([](Json& j) {
              j["images"][0]["world_from_rig"].erase("rotation");
              j["images"][0]["world_from_rig"].erase("rpy_deg");
            }),
            "alignment.json: images[0].world_from_rig: missing rotation (give \"rotation\" or "
            "\"rpy_deg\")");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["pairs"][0]["dropped"] = "because"; }),
            "alignment.json: pairs[0].dropped: given for a used pair");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["solver"][1]["iterations"] = 2.5; }),
            "alignment.json: solver[1].iterations: expected an integer, got the number 2.5");
}

TEST_F(AlignmentJsonTest, BrokenLensesNameTheField) {
  const auto error_after = [](const std::function<void(Json&)>& edit) {
    Json j = Json::parse(AlignmentToJson(PoselessAlignment()));
    edit(j);
    const Result<Alignment> r = ParseAlignment(j.dump(1), "alignment.json");
    return r.ok() ? std::string("(parsed fine)") : r.status().message();
  };
  EXPECT_EQ(error_after([](Json&) {}), "(parsed fine)");
  EXPECT_EQ(error_after([](Json& j) { j["lenses"][1]["focal_px"] = 0; }),
            "alignment.json: lenses[1].focal_px: must be positive, got 0");
  EXPECT_EQ(error_after([](Json& j) { j["lenses"][1]["camera"] = 0; }),
            "alignment.json: lenses[1].camera: camera 0 has a lens already");
  EXPECT_EQ(error_after([](Json& j) { j["lenses"][0].erase("k1"); }),
            "alignment.json: lenses[0].k1: missing required field");
  // A pose-less alignment without lenses (format version 1) still reads, and lends no lens.
  const Result<Alignment> old = [&] {
    Json j = Json::parse(AlignmentToJson(PoselessAlignment()));
    j.erase("lenses");
    j["version"] = 1;
    return ParseAlignment(j.dump(1), "alignment.json");
  }();
  ASSERT_TRUE(old.ok()) << old.status().message();
  EXPECT_TRUE(old->lenses.empty());
  EXPECT_EQ(LensOf(*old, 0), nullptr);
}

TEST_F(AlignmentJsonTest, NotJsonAndMissingFile) {
  const Result<Alignment> r = ParseAlignment("{\"format\": ", "alignment.json");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), StartsWith("alignment.json: not valid JSON: parse error"));
  EXPECT_EQ(r.status().message().find('\n'), std::string::npos);

  const Result<Alignment> missing = LoadAlignment(dir_ / "nope.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_TRUE(missing.status().is_input_error());
  EXPECT_THAT(missing.status().message(), HasSubstr("nope.json"));
}

TEST_F(AlignmentJsonTest, SavesAtomicallyAndLeavesNoTemporary) {
  const fs::path file = dir_ / "alignment.json";
  ASSERT_TRUE(SaveAlignment(PosedAlignment(), file).ok());
  EXPECT_EQ(Entries(), std::vector<std::string>{"alignment.json"});

  // Overwriting replaces the whole file, again without a leftover.
  ASSERT_TRUE(SaveAlignment(PoselessAlignment(), file).ok());
  EXPECT_EQ(Entries(), std::vector<std::string>{"alignment.json"});
  const Result<Alignment> loaded = LoadAlignment(file);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_FALSE(loaded->posed);

  // An alignment that would not read back is refused and the old file stays as it was.
  Alignment bad = PosedAlignment();
  bad.images[1].canvas_from_image(0, 0) = std::nan("");
  const Status s = SaveAlignment(bad, file);
  EXPECT_EQ(s.code(), StatusCode::kInternal);
  EXPECT_THAT(s.message(), HasSubstr("images[1].canvas_from_image: must be finite numbers"));
  EXPECT_EQ(Entries(), std::vector<std::string>{"alignment.json"});
  EXPECT_FALSE(LoadAlignment(file)->posed);

  // A folder that does not exist: an error, not a crash, and nothing written.
  EXPECT_FALSE(SaveAlignment(PosedAlignment(), dir_ / "missing" / "alignment.json").ok());
  EXPECT_EQ(Entries(), std::vector<std::string>{"alignment.json"});
}

}  // namespace
}  // namespace soffit
