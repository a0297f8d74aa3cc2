// soffit match A B: match one image pair coarse to fine and print the homography from B's
// pixels to A's with its support (engine/match, docs/matching.md).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/match/feature_extractor.h"
#include "engine/match/feature_store.h"
#include "engine/match/gray_image.h"
#include "engine/match/image_pyramid.h"
#include "engine/match/pair_matcher.h"
#include "io/status.h"
#include "tools/command_util.h"
#include "tools/commands.h"

namespace soffit {
namespace {

struct MatchArgs {
  std::string a;
  std::string b;
  bool json = false;
  std::vector<double> predicted;  // 9 numbers, row-major, B -> A
  std::string store;
  MatchOptions options;
};

ImageFeatures FeaturesFor(const std::string& path, const ImagePyramid& pyramid,
                          const MatchOptions& options, const FeatureStore* store) {
  const FeatureExtractor extractor(options);
  if (store == nullptr) return extractor.Extract(pyramid);
  const std::string key = FileStoreKey(path);
  Result<ImageFeatures> stored = store->GetFeatures(key, options.FeatureFingerprint());
  if (stored.ok() && stored->width == pyramid.width() && stored->height == pyramid.height()) {
    return std::move(stored).value();
  }
  // Missing, stale or corrupt: recompute and overwrite.
  ImageFeatures features = extractor.Extract(pyramid);
  ThrowIfError(store->PutFeatures(key, features));
  return features;
}

nlohmann::json LevelsToJson(const PairMatch& m) {
  nlohmann::json levels = nlohmann::json::array();
  for (const LevelStats& s : m.levels) {
    levels.push_back({{"level", s.level},
                      {"scale", s.scale},
                      {"method", s.method == LevelMethod::kSift ? "sift" : "guided"},
                      {"accepted", s.accepted},
                      {"tentative", s.tentative},
                      {"inliers", s.inliers},
                      {"rms_px", s.rms_px},
                      {"search_radius", s.search_radius}});
  }
  return levels;
}

void RunMatch(const MatchArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  ThrowIfError(args.options.Check());
  std::optional<Eigen::Matrix3d> predicted;
  if (!args.predicted.empty()) {
    Eigen::Matrix3d h;
    for (int i = 0; i < 9; ++i) h(i / 3, i % 3) = args.predicted[i];
    if (!h.allFinite() || h(2, 2) == 0) {
      throw StatusError(Status::Invalid("--predicted: not a usable homography"));
    }
    predicted = h;
  }
  const GrayImage a = ValueOrThrow(GrayImage::Read(args.a));
  const GrayImage b = ValueOrThrow(GrayImage::Read(args.b));
  std::unique_ptr<FeatureStore> store;
  if (!args.store.empty()) store = std::make_unique<FeatureStore>(args.store);

  const MatchOptions& o = args.options;
  PairMatch m;
  bool reused = false;
  const std::string key_a = store ? FileStoreKey(args.a) : "";
  const std::string key_b = store ? FileStoreKey(args.b) : "";
  if (store && !predicted) {
    Result<PairMatch> stored = store->GetMatch(key_a, key_b, o.MatchFingerprint());
    if (stored.ok()) {
      m = std::move(stored).value();
      reused = true;
    }
  }
  if (!reused) {
    const ImagePyramid pa = ImagePyramid::Build(a.view(), o.levels, o.downscale);
    const ImagePyramid pb = ImagePyramid::Build(b.view(), o.levels, o.downscale);
    const ImageFeatures fa = FeaturesFor(args.a, pa, o, store.get());
    const ImageFeatures fb = FeaturesFor(args.b, pb, o, store.get());
    m = PairMatcher(o).Match(pa, fa, pb, fb, predicted);
    if (store) ThrowIfError(store->PutMatch(key_a, key_b, m).status());
  }
  if (!m.ok) {
    throw StatusError(
        Status::Invalid(args.a + ": no overlap found with " + args.b + ": " + m.failure));
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  if (args.json) {
    nlohmann::json h = nlohmann::json::array();
    for (int i = 0; i < 9; ++i) h.push_back(m.a_from_b(i / 3, i % 3));
    const nlohmann::json j = {{"a", args.a},
                              {"b", args.b},
                              {"homography", h},
                              {"inliers", m.inliers},
                              {"inlier_ratio", m.inlier_ratio},
                              {"tentative", m.tentative},
                              {"rms_px", m.rms_px},
                              {"seed", MatchSeedName(m.seed)},
                              {"levels", LevelsToJson(m)},
                              {"reused", reused},
                              {"seconds", seconds}};
    std::cout << j.dump(2) << "\n";
    return;
  }
  char line[512];
  std::string out = "homography";
  for (int i = 0; i < 9; ++i) {
    std::snprintf(line, sizeof(line), " %.10g", m.a_from_b(i / 3, i % 3));
    out += line;
  }
  out += "\n";
  std::snprintf(line, sizeof(line),
                "inliers %d\ninlier_ratio %.4f\nrms_px %.4f\nseed %s\nseconds %.3f%s\n", m.inliers,
                m.inlier_ratio, m.rms_px, MatchSeedName(m.seed), seconds,
                reused ? " (reused from the store)" : "");
  out += line;
  std::cout << out;
}

}  // namespace

void AddMatchCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "match", "Match two overlapping images and print the homography from B's pixels to A's");
  auto args = std::make_shared<MatchArgs>();
  cmd->add_option("A", args->a, "The reference image")->required();
  cmd->add_option("B", args->b, "The image mapped onto A")->required();
  cmd->add_flag("--json", args->json, "Print the result as JSON on stdout");
  cmd->add_option("--predicted", args->predicted,
                  "A predicted B->A homography (9 numbers, row-major) for when SIFT finds "
                  "too little")
      ->expected(9)
      ->delimiter(',');
  cmd->add_option("--store", args->store,
                  "Folder to keep features and matches in, and reuse them from on reruns");
  cmd->add_option("--min-inliers", args->options.min_inliers,
                  "Fewest full-resolution inliers that make a match")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--min-ncc", args->options.min_ncc, "NCC acceptance threshold")
      ->check(CLI::Range(0.0, 1.0));
  cmd->callback([args, exit_code] {
    RunMatch(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
