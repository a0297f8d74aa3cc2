#include "io/atomic_file.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace soffit {
namespace {

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) / "soffit_atomic_file_test";
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  int FileCount() const {
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir_)) n += e.is_regular_file();
    return n;
  }
  std::filesystem::path dir_;
};

TEST_F(AtomicFileTest, UncommittedWriteLeavesNothing) {
  {
    AtomicFile f(dir_ / "out.bin");
    std::ofstream(f.temp_path()) << "half";
    EXPECT_FALSE(std::filesystem::exists(dir_ / "out.bin"));
  }
  EXPECT_EQ(FileCount(), 0);
}

TEST_F(AtomicFileTest, CommitReplacesTheOldFileWhole) {
  ASSERT_TRUE(WriteFileAtomically(dir_ / "a.json", "old").ok());
  ASSERT_TRUE(WriteFileAtomically(dir_ / "a.json", "new content").ok());
  Result<std::string> text = ReadSmallFile(dir_ / "a.json");
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(*text, "new content");
  EXPECT_EQ(FileCount(), 1);
}

TEST_F(AtomicFileTest, UnwritableFolderIsAnIoErrorNamingTheFile) {
  const Status s = WriteFileAtomically(dir_ / "no/such/folder/x.json", "x");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("x.json"), std::string::npos);
}

}  // namespace
}  // namespace soffit
