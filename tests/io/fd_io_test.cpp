#include "io/fd_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace soffit {
namespace {

TEST(WriteBehindTest, SyncsARealFileWithoutComplaint) {
  const std::filesystem::path path =
      std::filesystem::path(::testing::TempDir()) / "soffit_fd_io_test.bin";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ASSERT_GE(fd, 0);
  WriteBehind behind(4096, 16384);
  const std::vector<char> block(4096, 'x');
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(PwriteAll(fd, block.data(), block.size(), i * block.size()).ok());
    EXPECT_TRUE(behind.Wrote(fd, static_cast<int64_t>(block.size())).ok()) << "block " << i;
  }
  ::close(fd);
  EXPECT_EQ(std::filesystem::file_size(path), 10u * block.size());
  std::filesystem::remove(path);
}

// A failed fdatasync must come back to the writer: Linux reports a write-back error to one
// sync only, so dropping it would let the final fsync succeed on a damaged file. A pipe
// cannot be synced (EINVAL), which stands in for a disk error here.
TEST(WriteBehindTest, AFailedSyncIsReported) {
  int pipe_fds[2];
  ASSERT_EQ(::pipe(pipe_fds), 0);
  WriteBehind behind(1 << 20, 4 << 20);
  EXPECT_TRUE(behind.Wrote(pipe_fds[1], 3 << 20).ok());  // below both thresholds
  const Status s = behind.Wrote(pipe_fds[1], 1 << 20);   // reaches the sync
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("fdatasync"), std::string::npos) << s.message();
  ::close(pipe_fds[0]);
  ::close(pipe_fds[1]);
}

// With syncing turned off (sync_every 0) only the advisory start is asked for, which never
// fails the writer, even where it cannot be done.
TEST(WriteBehindTest, StartingAloneNeverFails) {
  int pipe_fds[2];
  ASSERT_EQ(::pipe(pipe_fds), 0);
  WriteBehind behind(1 << 20, 0);
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(behind.Wrote(pipe_fds[1], 1 << 20).ok());
  ::close(pipe_fds[0]);
  ::close(pipe_fds[1]);
}

}  // namespace
}  // namespace soffit
