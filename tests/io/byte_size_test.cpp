#include "io/byte_size.h"

#include <gtest/gtest.h>

namespace soffit {
namespace {

TEST(ByteSize, ParsesBinaryUnits) {
  EXPECT_EQ(*ParseByteSize("4096", "--memory"), 4096);
  EXPECT_EQ(*ParseByteSize("512MiB", "--memory"), 512LL << 20);
  EXPECT_EQ(*ParseByteSize("512M", "--memory"), 512LL << 20);
  EXPECT_EQ(*ParseByteSize("1GiB", "--memory"), 1LL << 30);
  EXPECT_EQ(*ParseByteSize("1.5g", "--memory"), 3LL << 29);
  EXPECT_EQ(*ParseByteSize("2 GB", "--memory"), 2LL << 30);
  EXPECT_EQ(*ParseByteSize("64k", "--memory"), 64 << 10);
}

TEST(ByteSize, RejectsNonsenseWithTheOptionName) {
  for (const char* bad : {"", "lots", "-1G", "12 parsecs", "1e30T", "nan"}) {
    Result<int64_t> r = ParseByteSize(bad, "--memory");
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.status().message(),
              std::string("--memory: expected a size such as 512MiB or 2GiB, got \"") + bad + "\"");
  }
}

}  // namespace
}  // namespace soffit
