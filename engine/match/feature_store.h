// FeatureStore: the folder where matching keeps its per-image features and per-pair matches,
// so memory does not grow with the survey and a rerun reuses what an earlier run computed.
//
// Layout under the root:
//   features/KEY.sfeat            one image's ImageFeatures (feature_file.h)
//   matches/KEYA__KEYB-HASH.smatch one pair's PairMatch (match_file.h)
// KEY is the caller's image key (the manifest path, say) with every character outside
// [A-Za-z0-9._-] replaced by '_'; when anything was replaced, a hash of the original key is
// appended so two keys never share a file. Pair files always carry the hash of the pair.
//
// Reuse is keyed by the options: a stored file written under other options (its fingerprint
// differs) reads as NotFound, like a missing one, so the caller recomputes and overwrites it.
// A corrupt file reads as Invalid, naming it. Every write is atomic (AtomicFile).
// Thread safety: reentrant; distinct keys may be read and written concurrently. Two writers
// of one key both succeed, and the file holds one of their (equal) results.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "engine/match/image_features.h"
#include "engine/match/pair_match.h"
#include "io/status.h"

namespace soffit {

// The store key of an image file: its absolute path, size and modification time, so an
// edited or replaced image is never matched with its predecessor's features. A file that
// cannot be examined keys as the path as given with size and time 0 (reading it will then
// report the error). Thread safety: reentrant (it only stats the file).
std::string FileStoreKey(const std::filesystem::path& file);

class FeatureStore {
 public:
  explicit FeatureStore(std::filesystem::path root);
  const std::filesystem::path& root() const { return root_; }

  std::filesystem::path FeaturePath(std::string_view image_key) const;
  std::filesystem::path MatchPath(std::string_view key_a, std::string_view key_b) const;

  // Creates the folders as needed.
  Status PutFeatures(std::string_view image_key, const ImageFeatures& features) const;
  // `fingerprint`: MatchOptions::FeatureFingerprint() of the run that wants them.
  Result<ImageFeatures> GetFeatures(std::string_view image_key, uint64_t fingerprint) const;

  // Returns the match as the store now holds it (its points f32), which is what a later
  // GetMatch gives: a caller that goes on with it solves on the numbers a rerun will.
  Result<PairMatch> PutMatch(std::string_view key_a, std::string_view key_b,
                             const PairMatch& match) const;
  // `fingerprint`: MatchOptions::MatchFingerprint().
  Result<PairMatch> GetMatch(std::string_view key_a, std::string_view key_b,
                             uint64_t fingerprint) const;

 private:
  std::filesystem::path root_;
};

}  // namespace soffit
