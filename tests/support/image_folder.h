// A test fixture with a fresh folder of its own for image files: made empty before each test,
// removed after it. Named after the test suite, so suites in one binary never share it.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace soffit::testing {

class ImageFolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           (std::string("soffit_") +
            ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  // A flat mid-grey 8-bit PGM of w x h pixels.
  void WritePgm(const std::string& name, int w, int h) {
    std::ofstream out(dir_ / name, std::ios::binary);
    out << "P5\n" << w << " " << h << "\n255\n" << std::string(static_cast<size_t>(w) * h, '\x80');
  }
  std::filesystem::path dir_;
};

}  // namespace soffit::testing
