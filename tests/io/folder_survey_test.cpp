// The folder form's layout CSV with its optional camera column (io/folder_survey.cpp). The
// layout without the column is covered by tests/io/survey_json_test.cpp's FolderSurveyTest.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "io/survey_json.h"
#include "tests/support/image_folder.h"

namespace soffit {
namespace {

using ::testing::HasSubstr;

class FolderCameraColumnTest : public testing::ImageFolderTest {
 protected:
  void WriteLayout(const std::string& text) { std::ofstream(dir_ / "layout.csv") << text; }
  Result<Survey> Load() { return LoadFolderSurvey(dir_, 1, dir_ / "layout.csv"); }
  // The message of a load that must fail ("(loaded)" when it does not).
  std::string LoadError() {
    const Result<Survey> r = Load();
    EXPECT_FALSE(r.ok());
    return r.ok() ? "(loaded)" : r.status().message();
  }
};

TEST_F(FolderCameraColumnTest, SameSizedImagesOfTwoNamedCamerasAreTwoCameras) {
  for (const char* n : {"l0.pgm", "r0.pgm", "l1.pgm", "r1.pgm"}) WritePgm(n, 32, 24);
  // The rig's two cameras share each instant's order: the slot is (strip, order, camera).
  WriteLayout(
      "path,strip,order,camera\nl0.pgm,0,0,left\nr0.pgm,0,0,right\n"
      "l1.pgm,0,1,left\nr1.pgm,0,1,right\n");
  Result<Survey> r = Load();
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->cameras.size(), 2u);
  EXPECT_EQ(r->cameras[0].id, "left");
  EXPECT_EQ(r->cameras[1].id, "right");
  EXPECT_EQ(r->cameras[1].width, 32);
  EXPECT_EQ(r->cameras[1].fx, 0.0);  // intrinsics unknown, as without the column
  ASSERT_EQ(r->images.size(), 4u);
  EXPECT_EQ(r->images[0].camera, 0);
  EXPECT_EQ(r->images[1].camera, 1);
  EXPECT_EQ(r->images[2].camera, 0);
  EXPECT_EQ(r->images[3].camera, 1);
  EXPECT_EQ(r->images[3].order, 1);
}

TEST_F(FolderCameraColumnTest, WithoutTheColumnSameSizedImagesShareOneCamera) {
  for (const char* n : {"l0.pgm", "r0.pgm"}) WritePgm(n, 32, 24);
  WriteLayout("l0.pgm,0,0\nr0.pgm,0,1\n");
  Result<Survey> r = Load();
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->cameras.size(), 1u);
  EXPECT_EQ(r->cameras[0].id, "camera0");
}

TEST_F(FolderCameraColumnTest, ReportsABadCameraNameWithFileLineAndField) {
  WritePgm("a.pgm", 8, 8);
  WriteLayout("path,strip,order,camera\na.pgm,0,0,left cam\n");
  const std::string error = LoadError();
  EXPECT_THAT(error, HasSubstr("layout.csv: line 2: camera: must be a name"));
  EXPECT_THAT(error, HasSubstr("\"left cam\""));
  EXPECT_EQ(error.find('\n'), std::string::npos);

  WriteLayout("path,strip,order,camera\na.pgm,0,0,\n");
  EXPECT_THAT(LoadError(), HasSubstr("layout.csv: line 2: camera: must be a name"));
}

TEST_F(FolderCameraColumnTest, ReportsACameraWhoseImagesDifferInSize) {
  WritePgm("a.pgm", 32, 24);
  WritePgm("b.pgm", 16, 12);
  WriteLayout("a.pgm,0,0,c0\nb.pgm,0,1,c0\n");
  EXPECT_THAT(LoadError(),
              HasSubstr("layout.csv: line 2: camera: b.pgm is 16x12 but camera \"c0\" is 32x24"));
}

TEST_F(FolderCameraColumnTest, ReportsLinesWithAndWithoutTheColumn) {
  for (const char* n : {"a.pgm", "b.pgm"}) WritePgm(n, 8, 8);
  WriteLayout("a.pgm,0,0,c0\nb.pgm,0,1\n");
  EXPECT_THAT(LoadError(), HasSubstr("layout.csv: line 2: expected path,strip,order,camera"));
}

TEST_F(FolderCameraColumnTest, ASlotTakenTwiceByOneCameraIsReported) {
  for (const char* n : {"a.pgm", "b.pgm"}) WritePgm(n, 8, 8);
  WriteLayout("a.pgm,0,0,c0\nb.pgm,0,0,c0\n");
  EXPECT_THAT(LoadError(), HasSubstr("already has an image from this camera"));
}

}  // namespace
}  // namespace soffit
