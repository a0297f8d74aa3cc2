// The matcher's files: features and matches round trip bit for bit, corruption of any kind is
// reported naming the file, and the store reuses only what the same options produced.
#include "engine/match/feature_store.h"

#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "engine/match/feature_extractor.h"
#include "engine/match/feature_file.h"
#include "engine/match/match_file.h"
#include "engine/match/pair_matcher.h"
#include "tests/engine/match/concrete_texture.h"

namespace soffit {
namespace {

using testing::ConcreteTexture;
using ::testing::HasSubstr;
using testing::MakeAFromB;
using testing::RenderImage;
using testing::TextureParams;

class FeatureStoreTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const ConcreteTexture texture{TextureParams{}};
    a_ = new GrayImage(RenderImage(texture, 640, 480, Eigen::Matrix3d::Identity(), {1, 0, 1, 1}));
    b_ = new GrayImage(RenderImage(texture, 640, 480, MakeAFromB(1, 1, 220, 10), {1, 0, 1, 2}));
  }
  static void TearDownTestSuite() {
    delete a_;
    delete b_;
  }
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) / "soffit_feature_store_test";
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static ImageFeatures Features(const GrayImage& image, const MatchOptions& o = {}) {
    return FeatureExtractor(o).Extract(ImagePyramid::Build(image.view(), o.levels, o.downscale));
  }
  static std::string ReadBytes(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  static void WriteBytes(const std::filesystem::path& p, const std::string& bytes) {
    std::ofstream(p, std::ios::binary) << bytes;
  }

  static GrayImage* a_;
  static GrayImage* b_;
  std::filesystem::path dir_;
};
GrayImage* FeatureStoreTest::a_ = nullptr;
GrayImage* FeatureStoreTest::b_ = nullptr;

void ExpectSameFeatures(const ImageFeatures& x, const ImageFeatures& y) {
  EXPECT_EQ(x.width, y.width);
  EXPECT_EQ(x.height, y.height);
  EXPECT_EQ(x.levels, y.levels);
  EXPECT_EQ(x.downscale, y.downscale);
  EXPECT_EQ(x.options_fingerprint, y.options_fingerprint);
  ASSERT_EQ(x.sift.size(), y.sift.size());
  for (size_t i = 0; i < x.sift.size(); ++i) {
    EXPECT_EQ(x.sift[i].x, y.sift[i].x);
    EXPECT_EQ(x.sift[i].y, y.sift[i].y);
    EXPECT_EQ(x.sift[i].size, y.sift[i].size);
    EXPECT_EQ(x.sift[i].angle, y.sift[i].angle);
    EXPECT_EQ(x.sift[i].response, y.sift[i].response);
    EXPECT_EQ(x.sift[i].octave, y.sift[i].octave);
  }
  EXPECT_EQ(x.descriptors, y.descriptors);
  EXPECT_EQ(x.corners, y.corners);
}

TEST_F(FeatureStoreTest, FeaturesRoundTrip) {
  const ImageFeatures f = Features(*a_);
  ASSERT_GT(f.sift.size(), 20u);
  ASSERT_EQ(f.corners.size(), 3u);
  for (const auto& level : f.corners) EXPECT_GT(level.size(), 20u);
  const auto path = dir_ / "a.sfeat";
  ASSERT_TRUE(WriteImageFeatures(path, f).ok());
  const Result<ImageFeatures> back = ReadImageFeatures(path);
  ASSERT_TRUE(back.ok()) << back.status().message();
  ExpectSameFeatures(f, *back);
  // Compact: the file is the arrays and a small header, nothing more.
  EXPECT_LT(std::filesystem::file_size(path), static_cast<uintmax_t>(f.bytes() + 128));
}

TEST_F(FeatureStoreTest, CorruptFeatureFilesAreRejectedNamingTheFile) {
  const auto path = dir_ / "a.sfeat";
  ASSERT_TRUE(WriteImageFeatures(path, Features(*a_)).ok());
  const std::string good = ReadBytes(path);

  auto expect_invalid = [&](const std::string& bytes, const std::string& what) -> std::string {
    WriteBytes(path, bytes);
    const Result<ImageFeatures> r = ReadImageFeatures(path);
    EXPECT_FALSE(r.ok()) << what;
    if (r.ok()) return "";
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput) << what;
    EXPECT_THAT(r.status().message(), HasSubstr(path.string() + ": ")) << what;
    return r.status().message();
  };
  std::string bad = good;
  bad[0] = 'X';
  EXPECT_THAT(expect_invalid(bad, "magic"), HasSubstr("bad magic"));
  bad = good;
  bad[8] = 2;  // version
  EXPECT_THAT(expect_invalid(bad, "version"), HasSubstr("version 2 is not supported"));
  EXPECT_THAT(expect_invalid(good.substr(0, good.size() - 9), "truncated"), HasSubstr("truncated"));
  EXPECT_THAT(expect_invalid(good + "xx", "padded"), HasSubstr("bytes but its header"));
  bad = good;
  bad[good.size() / 2] ^= 0x10;  // a flipped bit inside the descriptors
  EXPECT_THAT(expect_invalid(bad, "bit flip"), HasSubstr("checksum"));
  bad = good;
  bad[43] = static_cast<char>(0x7f);  // the sift count's high byte: a size far past the file
  EXPECT_THAT(expect_invalid(bad, "count"), HasSubstr("header describes"));
  EXPECT_THAT(expect_invalid("", "empty"), HasSubstr("bad magic"));

  const Result<ImageFeatures> missing = ReadImageFeatures(dir_ / "nothing.sfeat");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("nothing.sfeat"));
}

TEST_F(FeatureStoreTest, MatchesRoundTripAndCorruptionIsRejected) {
  const PairMatcher matcher{MatchOptions{}};
  const PairMatch m = matcher.Match(a_->view(), b_->view());
  ASSERT_TRUE(m.ok) << m.failure;
  const auto path = dir_ / "ab.smatch";
  ASSERT_TRUE(WritePairMatch(path, m).ok());
  const Result<PairMatch> back = ReadPairMatch(path);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->ok, m.ok);
  EXPECT_EQ(back->seed, m.seed);
  EXPECT_EQ(back->a_from_b, m.a_from_b);
  EXPECT_EQ(back->inliers, m.inliers);
  EXPECT_EQ(back->tentative, m.tentative);
  EXPECT_EQ(back->inlier_ratio, m.inlier_ratio);
  EXPECT_EQ(back->rms_px, m.rms_px);
  EXPECT_EQ(back->options_fingerprint, m.options_fingerprint);
  ASSERT_EQ(back->levels.size(), m.levels.size());
  for (size_t i = 0; i < m.levels.size(); ++i) {
    EXPECT_EQ(back->levels[i].level, m.levels[i].level);
    EXPECT_EQ(back->levels[i].method, m.levels[i].method);
    EXPECT_EQ(back->levels[i].accepted, m.levels[i].accepted);
    EXPECT_EQ(back->levels[i].inliers, m.levels[i].inliers);
    EXPECT_EQ(back->levels[i].tentative, m.levels[i].tentative);
    EXPECT_EQ(back->levels[i].search_radius, m.levels[i].search_radius);
  }
  ASSERT_EQ(back->pairs.size(), m.pairs.size());
  for (size_t i = 0; i < m.pairs.size(); ++i) {
    EXPECT_NEAR((back->pairs[i].point_in_a - m.pairs[i].point_in_a).norm(), 0, 1e-3);
    EXPECT_NEAR((back->pairs[i].point_in_b - m.pairs[i].point_in_b).norm(), 0, 1e-3);
    EXPECT_EQ(back->pairs[i].ncc, m.pairs[i].ncc);
  }

  // A failed match round-trips its reason.
  PairMatch failed;
  failed.failure = "no overlap: nothing in common";
  ASSERT_TRUE(WritePairMatch(path, failed).ok());
  EXPECT_EQ(ReadPairMatch(path)->failure, failed.failure);
  EXPECT_FALSE(ReadPairMatch(path)->ok);

  ASSERT_TRUE(WritePairMatch(path, m).ok());
  const std::string good = ReadBytes(path);
  for (size_t at : {size_t{0}, size_t{9}, size_t{30}, good.size() / 2, good.size() - 1}) {
    std::string bad = good;
    bad[at] ^= 0x04;
    WriteBytes(path, bad);
    const Result<PairMatch> r = ReadPairMatch(path);
    EXPECT_FALSE(r.ok()) << "flipped byte " << at;
    EXPECT_THAT(r.status().message(), HasSubstr(path.string() + ": "));
  }
  WriteBytes(path, good.substr(0, good.size() - 30));
  EXPECT_FALSE(ReadPairMatch(path).ok());
  WriteBytes(path, ReadBytes(dir_ / "nothing"));
  EXPECT_THAT(ReadPairMatch(path).status().message(), HasSubstr("bad magic"));
}

TEST_F(FeatureStoreTest, StoreReusesOnlyWhatTheSameOptionsProduced) {
  const FeatureStore store(dir_ / "store");
  const MatchOptions options;
  const std::string key = "images/strip 0/f001.jpg";
  EXPECT_EQ(store.GetFeatures(key, options.FeatureFingerprint()).status().code(),
            StatusCode::kNotFound);
  const ImageFeatures f = Features(*a_);
  ASSERT_TRUE(store.PutFeatures(key, f).ok());
  EXPECT_EQ(store.FeaturePath(key).parent_path(), dir_ / "store" / "features");
  EXPECT_THAT(store.FeaturePath(key).filename().string(), HasSubstr("images_strip_0_f001.jpg-"));
  // Keys that differ only in characters the file name cannot hold still get their own files.
  EXPECT_NE(store.FeaturePath("a/b"), store.FeaturePath("a_b"));
  EXPECT_NE(store.MatchPath("a", "b__c"), store.MatchPath("a__b", "c"));

  const Result<ImageFeatures> again = store.GetFeatures(key, options.FeatureFingerprint());
  ASSERT_TRUE(again.ok()) << again.status().message();
  ExpectSameFeatures(f, *again);

  MatchOptions other;
  other.max_corners = 500;
  const auto stale = store.GetFeatures(key, other.FeatureFingerprint());
  EXPECT_EQ(stale.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(stale.status().message(), HasSubstr("stale"));
  // Options that matter only to matching leave features reusable but not matches.
  other = MatchOptions{};
  other.min_ncc = 0.9;
  EXPECT_EQ(other.FeatureFingerprint(), options.FeatureFingerprint());
  EXPECT_NE(other.MatchFingerprint(), options.MatchFingerprint());

  const PairMatch m = PairMatcher(options).Match(a_->view(), b_->view());
  ASSERT_TRUE(store.PutMatch("a", "b", m).ok());
  EXPECT_TRUE(store.GetMatch("a", "b", options.MatchFingerprint()).ok());
  EXPECT_EQ(store.GetMatch("a", "b", other.MatchFingerprint()).status().code(),
            StatusCode::kNotFound);
  EXPECT_EQ(store.GetMatch("b", "a", options.MatchFingerprint()).status().code(),
            StatusCode::kNotFound);
  // No temporary files are left behind.
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir_)) {
    EXPECT_THAT(e.path().string(), ::testing::Not(HasSubstr(".tmp-")));
  }
}

}  // namespace
}  // namespace soffit
