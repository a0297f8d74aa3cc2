#include "io/survey_json.h"

#include <filesystem>
#include <fstream>
#include <functional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/canvas.h"
#include "io/image_check.h"
#include "tests/support/image_folder.h"

namespace soffit {
namespace {

using ::testing::HasSubstr;
using Json = nlohmann::json;

// A small but complete manifest: two cameras on a rig, two strips, one plane, a line, a marker.
Json BaseManifest() {
  Json images = Json::array();
  for (int strip = 0; strip < 2; ++strip) {
    for (int order = 0; order < 3; ++order) {
      for (const char* cam : {"left", "right"}) {
        images.push_back({{"path", "images/s" + std::to_string(strip) + "_" +
                                       std::to_string(order) + "_" + cam + ".jpg"},
                          {"camera", cam},
                          {"strip", strip},
                          {"order", order},
                          {"pose",
                           {{"position", {0.3 * order, 0.8 * strip, 0.0}},
                            {"rpy_deg", {0.5, -0.25, 1.0}},
                            {"sigma_position", {0.2, 0.05, 0.05}},
                            {"sigma_rpy_deg", {1.0, 1.0, 1.0}}}}});
      }
    }
  }
  return {
      {"format", "soffit-survey"},
      {"version", 1},
      {"name", "unit"},
      {"cameras",
       {{{"id", "left"},
         {"width", 640},
         {"height", 480},
         {"fx", 800.0},
         {"fy", 800.0},
         {"cx", 319.5},
         {"cy", 239.5},
         {"distortion", {{"k1", -0.05}, {"k2", 0.01}, {"p1", 0.0}, {"p2", 0.0}}},
         {"rig_pose", {{"position", {0.0, -0.2, 0.0}}, {"rpy_deg", {0.0, 0.0, 0.0}}}}},
        {{"id", "right"},
         {"width", 640},
         {"height", 480},
         {"fx", 800.0},
         {"fy", 800.0},
         {"cx", 319.5},
         {"cy", 239.5},
         {"rig_pose", {{"position", {0.0, 0.2, 0.0}}, {"rpy_deg", {0.0, 0.0, 0.0}}}}}}},
      {"images", images},
      {"surface",
       {{"planes",
         {{{"id", "soffit"},
           {"origin", {0.0, 0.0, 2.0}},
           {"u_axis", {1.0, 0.0, 0.0}},
           {"v_axis", {0.0, 1.0, 0.0}},
           {"extent", {{"u", {-1.0, 2.0}}, {"v", {-1.0, 2.0}}}}}}},
        {"lines", {{{"id", "bevel"}, {"from", {-1.0, 0.5, 2.0}}, {"to", {2.0, 0.5, 2.0}}}}}}},
      {"markers", {{{"id", "M1"}, {"position", {0.5, 0.5, 2.0}}, {"diameter_m", 0.05}}}},
      {"output", {{"gsd_mm", 0.5}, {"tile_size", 256}}},
  };
}

Result<Survey> Parse(const Json& j) { return ParseSurvey(j.dump(), "dir/survey.json"); }

// Applies `mutate` to the base manifest and returns the error message it produces.
std::string ErrorAfter(const std::function<void(Json&)>& mutate) {
  Json j = BaseManifest();
  mutate(j);
  Result<Survey> r = Parse(j);
  EXPECT_FALSE(r.ok()) << "expected a rejection";
  if (r.ok()) return "";
  EXPECT_TRUE(r.status().is_input_error());
  return r.status().message();
}

TEST(SurveyJson, ParsesTheBaseManifest) {
  Result<Survey> r = Parse(BaseManifest());
  ASSERT_TRUE(r.ok()) << r.status().message();
  const Survey& s = *r;
  EXPECT_EQ(s.cameras.size(), 2u);
  EXPECT_EQ(s.images.size(), 12u);
  EXPECT_EQ(s.strip_count(), 2);
  EXPECT_TRUE(s.has_poses());
  EXPECT_EQ(s.images[1].camera, 1);
  EXPECT_EQ(s.images[0].file, std::filesystem::path("dir/images/s0_0_left.jpg"));
  EXPECT_DOUBLE_EQ(s.cameras[0].k1, -0.05);
  EXPECT_DOUBLE_EQ(s.cameras[1].rig_from_camera.position.y(), 0.2);
  EXPECT_EQ(s.lines.size(), 1u);
  EXPECT_EQ(s.markers.size(), 1u);
  EXPECT_DOUBLE_EQ(s.output.gsd_mm, 0.5);
}

TEST(SurveyJson, RoundTripsThroughJson) {
  Result<Survey> a = Parse(BaseManifest());
  ASSERT_TRUE(a.ok()) << a.status().message();
  Result<Survey> b = ParseSurvey(SurveyToJson(*a), "dir/survey.json");
  ASSERT_TRUE(b.ok()) << b.status().message();
  ASSERT_EQ(a->images.size(), b->images.size());
  for (size_t i = 0; i < a->images.size(); ++i) {
    EXPECT_EQ(a->images[i].path, b->images[i].path);
    EXPECT_EQ(a->images[i].camera, b->images[i].camera);
    EXPECT_EQ(a->images[i].strip, b->images[i].strip);
    EXPECT_EQ(a->images[i].order, b->images[i].order);
    const Pose& pa = a->images[i].rough_pose->world_from_rig;
    const Pose& pb = b->images[i].rough_pose->world_from_rig;
    EXPECT_LT((pa.rotation - pb.rotation).norm(), 1e-12);
    EXPECT_LT((pa.position - pb.position).norm(), 1e-12);
    EXPECT_EQ(a->images[i].rough_pose->sigma_position_m, b->images[i].rough_pose->sigma_position_m);
  }
  EXPECT_EQ(a->cameras[0].k2, b->cameras[0].k2);
  EXPECT_EQ(a->planes[0].u_max, b->planes[0].u_max);
  EXPECT_EQ(a->markers[0].diameter_m, b->markers[0].diameter_m);
}

TEST(SurveyJson, SaveAndLoadFromDisk) {
  const auto dir = std::filesystem::temp_directory_path() / "soffit_survey_json_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Result<Survey> a = Parse(BaseManifest());
  ASSERT_TRUE(a.ok());
  ASSERT_TRUE(SaveSurvey(*a, dir / "survey.json").ok());
  Result<Survey> b = LoadSurvey(dir / "survey.json");
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->images[3].file, dir / "images/s0_1_right.jpg");
  // No temporary is left next to the manifest.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
  std::filesystem::remove_all(dir);
}

TEST(SurveyJson, RejectsMissingFields) {
  EXPECT_EQ(ErrorAfter([](Json& j) { j["cameras"][0].erase("fx"); }),
            "dir/survey.json: cameras[0].fx: missing required field");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][4].erase("strip"); }),
            "dir/survey.json: images[4].strip: missing required field");
  EXPECT_EQ(ErrorAfter([](Json& j) { j.erase("images"); }),
            "dir/survey.json: images: missing required field");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["surface"]["planes"][0].erase("v_axis"); }),
            "dir/survey.json: surface.planes[0].v_axis: missing required field");
}

TEST(SurveyJson, RejectsWrongTypes) {
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][12 - 1]["camera"] = 3; }),
              HasSubstr("dir/survey.json: images[11].camera: expected a string, got the number 3"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["cameras"][1]["width"] = "wide"; }),
              HasSubstr("cameras[1].width: expected an integer"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][0]["order"] = 1.5; }),
              HasSubstr("images[0].order: expected an integer"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][2]["pose"]["position"] = {1, 2}; }),
              HasSubstr("images[2].pose.position: expected 3 numbers"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["cameras"] = Json::object(); }),
              HasSubstr("cameras: expected an array"));
}

TEST(SurveyJson, RejectsNanAndInfinity) {
  // JSON cannot hold NaN: writers emit null (read as missing) or a string.
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][5]["pose"]["position"][1] = nullptr; }),
            "dir/survey.json: images[5].pose.position[1]: expected a number, got null");
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][5]["pose"]["rpy_deg"][0] = "NaN"; }),
              HasSubstr("images[5].pose.rpy_deg[0]: expected a finite number, got NaN"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["cameras"][0]["fx"] = "inf"; }),
              HasSubstr("cameras[0].fx: expected a finite number, got inf"));
  // A literal NaN token is not JSON at all.
  Result<Survey> r = ParseSurvey(R"({"format": NaN})", "x/survey.json");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("x/survey.json: not valid JSON"));
}

TEST(SurveyJson, RejectsUnknownCameraIds) {
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][7]["camera"] = "centre"; }),
            "dir/survey.json: images[7].camera: unknown camera id \"centre\"");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["cameras"][1]["id"] = "left"; }),
            "dir/survey.json: cameras[1].id: duplicate camera id \"left\"");
}

TEST(SurveyJson, RejectsDuplicateImagePaths) {
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][3]["path"] = j["images"][1]["path"]; }),
            "dir/survey.json: images[3].path: duplicate image path \"images/s0_0_right.jpg\" "
            "(also images[1])");
  // The same file spelt differently is still the same file.
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][3]["path"] = "images/./s0_0_right.jpg"; }),
              HasSubstr("images[3].path: duplicate image path"));
}

TEST(SurveyJson, RejectsBadPlaneAxes) {
  EXPECT_EQ(ErrorAfter([](Json& j) { j["surface"]["planes"][0]["u_axis"] = {2.0, 0.0, 0.0}; }),
            "dir/survey.json: surface.planes[0].u_axis: not a unit vector (length 2)");
  EXPECT_EQ(ErrorAfter([](Json& j) {
              j["surface"]["planes"][0]["v_axis"] = {0.6, 0.8, 0.0};
            }),
            "dir/survey.json: surface.planes[0].v_axis: not orthogonal to u_axis (dot product 0.6)");
}

TEST(SurveyJson, RejectsNegativeSizes) {
  EXPECT_EQ(ErrorAfter([](Json& j) { j["cameras"][0]["width"] = -640; }),
            "dir/survey.json: cameras[0].width: must be positive, got -640");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["cameras"][1]["fy"] = -1.0; }),
            "dir/survey.json: cameras[1].fy: must be positive, got -1");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["output"]["gsd_mm"] = -0.5; }),
            "dir/survey.json: output.gsd_mm: must be positive, got -0.5");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["surface"]["planes"][0]["extent"]["u"] = {2.0, -1.0}; }),
            "dir/survey.json: surface.planes[0].extent.u: must be [min, max] with max > min");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][2]["pose"]["sigma_position"][0] = -0.1; }),
            "dir/survey.json: images[2].pose.sigma_position[0]: must be positive, got -0.1");
  EXPECT_EQ(ErrorAfter([](Json& j) { j["images"][2]["strip"] = -1; }),
            "dir/survey.json: images[2].strip: must be >= 0, got -1");
}

TEST(SurveyJson, RejectsInconsistentStructure) {
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][2].erase("pose"); }),
              HasSubstr("images[2].pose: missing, but other images have one"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["images"][2]["order"] = 0; }),
              HasSubstr("images[2].order: strip 0 order 0 already has an image from this camera"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["version"] = 7; }),
              HasSubstr("version: unsupported version 7"));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["format"] = "pto"; }),
              HasSubstr("format: expected \"soffit-survey\""));
  EXPECT_THAT(ErrorAfter([](Json& j) { j["surface"]["planes"] = Json::array(); }),
              HasSubstr("surface.planes: a survey with poses needs at least one plane"));
}

TEST(SurveyJson, CanvasFromImageAgreesWithRayCasting) {
  Result<Survey> r = Parse(BaseManifest());
  ASSERT_TRUE(r.ok());
  const Survey& s = *r;
  const CanvasGeometry canvas = CanvasGeometry::ForSurvey(s);
  EXPECT_EQ(canvas.width, 6000);
  for (const SurveyImage& im : s.images) {
    const Camera& cam = s.cameras[im.camera];
    const Pose world_from_camera = im.rough_pose->world_from_rig * cam.rig_from_camera;
    const Eigen::Matrix3d h = CanvasFromImage(cam, im.rough_pose->world_from_rig, canvas);
    for (const Eigen::Vector2d& px : {Eigen::Vector2d(10, 20), Eigen::Vector2d(600, 400)}) {
      Eigen::Vector3d p;
      ASSERT_TRUE(IntersectPlane(cam, world_from_camera, canvas.plane, px, &p));
      const Eigen::Vector2d expected = canvas.CanvasFromUv(canvas.plane.UvOf(p));
      const Eigen::Vector2d got = ApplyHomography(h, cam.UndistortPixel(px));
      EXPECT_LT((expected - got).norm(), 1e-6);
      // And back: projecting the plane point lands on the pixel.
      const Eigen::Vector2d back = cam.Project(world_from_camera.Inverse().Apply(p));
      EXPECT_LT((back - px).norm(), 1e-6);
    }
  }
}

using FolderSurveyTest = testing::ImageFolderTest;

TEST_F(FolderSurveyTest, CutsSortedImagesIntoStrips) {
  for (int i = 0; i < 7; ++i) WritePgm("f" + std::to_string(i) + ".pgm", 32, 24);
  WritePgm("notes.txt", 1, 1);  // not an image extension: ignored
  Result<Survey> r = LoadFolderSurvey(dir_, 2);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->images.size(), 7u);
  EXPECT_EQ(r->strip_count(), 2);
  EXPECT_FALSE(r->has_poses());
  ASSERT_EQ(r->cameras.size(), 1u);
  EXPECT_EQ(r->cameras[0].width, 32);
  EXPECT_EQ(r->images[3].path, "f3.pgm");
  EXPECT_EQ(r->images[3].strip, 0);  // 7 into 2 strips: 4 then 3
  EXPECT_EQ(r->images[4].strip, 1);
  EXPECT_EQ(r->images[4].order, 0);
}

TEST_F(FolderSurveyTest, ReadsAnExplicitLayout) {
  for (int i = 0; i < 5; ++i) WritePgm("f" + std::to_string(i) + ".pgm", 32, 24);
  {
    std::ofstream csv(dir_ / "layout.csv");
    csv << "path,strip,order\n";
    for (int i = 0; i < 5; ++i) csv << "f" << i << ".pgm," << (i < 3 ? 0 : 1) << "," << i % 3 << "\n";
  }
  Result<Survey> r = LoadFolderSurvey(dir_, 1, dir_ / "layout.csv");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->images.size(), 5u);
  EXPECT_EQ(r->strip_count(), 2);
  EXPECT_EQ(r->images[4].strip, 1);
  EXPECT_EQ(r->images[4].order, 1);
}

TEST_F(FolderSurveyTest, ReportsBadLayoutLines) {
  WritePgm("a.pgm", 8, 8);
  {
    std::ofstream csv(dir_ / "layout.csv");
    csv << "path,strip,order\na.pgm,0,zero\n";
  }
  Result<Survey> r = LoadFolderSurvey(dir_, 1, dir_ / "layout.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("layout.csv: line 2: strip and order must be integers"));
}

TEST_F(FolderSurveyTest, ImageCheckSkipsOrFailsByPolicy) {
  WritePgm("a.pgm", 640, 480);
  WritePgm("b.pgm", 320, 240);  // wrong size for its camera
  Json j = BaseManifest();
  j["images"] = Json::array();
  const char* names[] = {"a.pgm", "b.pgm", "missing.pgm"};
  for (int i = 0; i < 3; ++i) {
    j["images"].push_back({{"path", names[i]}, {"camera", "left"}, {"strip", 0}, {"order", i}});
  }
  j["surface"]["planes"] = Json::array();
  Result<Survey> parsed = ParseSurvey(j.dump(), dir_ / "survey.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();

  Survey fail_copy = *parsed;
  Result<ImageCheckReport> failed = CheckSurveyImages(&fail_copy, BadImagePolicy::kFail);
  ASSERT_FALSE(failed.ok());
  EXPECT_THAT(failed.status().message(),
              HasSubstr("images[1].path: b.pgm is 320x240 but camera \"left\" is 640x480"));

  Survey skip_copy = *parsed;
  Result<ImageCheckReport> skipped = CheckSurveyImages(&skip_copy, BadImagePolicy::kSkip);
  ASSERT_TRUE(skipped.ok()) << skipped.status().message();
  ASSERT_EQ(skipped->skipped.size(), 2u);
  EXPECT_EQ(skipped->skipped[0].path, "b.pgm");
  EXPECT_EQ(skipped->skipped[1].path, "missing.pgm");
  EXPECT_THAT(skipped->skipped[1].reason, HasSubstr("image file does not exist"));
  EXPECT_EQ(skip_copy.images.size(), 1u);
}

}  // namespace
}  // namespace soffit
