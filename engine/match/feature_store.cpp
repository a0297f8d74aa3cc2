#include "engine/match/feature_store.h"

#include <cstdio>
#include <string>
#include <system_error>

#include "engine/match/feature_file.h"
#include "engine/match/match_file.h"
#include "io/atomic_file.h"

namespace soffit {
namespace {

uint32_t Fnv1a32(std::string_view s) {
  uint32_t h = 2166136261u;
  for (char c : s) h = (h ^ static_cast<unsigned char>(c)) * 16777619u;
  return h;
}

std::string Hex8(uint32_t v) {
  char buf[9];
  std::snprintf(buf, sizeof(buf), "%08x", v);
  return buf;
}

bool SafeChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == '-';
}

// Keys longer than this are cut (and hashed) so names stay within filesystem limits.
constexpr size_t kMaxKeyChars = 96;

std::string SafeName(std::string_view key) {
  std::string out;
  bool changed = key.empty() || key.size() > kMaxKeyChars || key[0] == '.';
  for (char c : key.substr(0, kMaxKeyChars)) {
    if (SafeChar(c)) {
      out.push_back(c);
    } else {
      out.push_back('_');
      changed = true;
    }
  }
  if (changed) out += "-" + Hex8(Fnv1a32(key));
  return out;
}

Status MakeFolder(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::IoError(dir.string() + ": cannot create folder: " + ec.message());
  return Status::Ok();
}

}  // namespace

std::string FileStoreKey(const std::filesystem::path& file) {
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(file, ec);
  if (ec) return file.string() + "@0@0";
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) return absolute.string() + "@0@0";
  const auto mtime = std::filesystem::last_write_time(file, ec).time_since_epoch().count();
  if (ec) return absolute.string() + "@" + std::to_string(size) + "@0";
  return absolute.string() + "@" + std::to_string(size) + "@" + std::to_string(mtime);
}

FeatureStore::FeatureStore(std::filesystem::path root) : root_(std::move(root)) {}

std::filesystem::path FeatureStore::FeaturePath(std::string_view image_key) const {
  return root_ / "features" / (SafeName(image_key) + ".sfeat");
}

std::filesystem::path FeatureStore::MatchPath(std::string_view key_a,
                                              std::string_view key_b) const {
  std::string pair(key_a);
  pair.push_back('\0');
  pair.append(key_b);
  return root_ / "matches" /
         (SafeName(key_a) + "__" + SafeName(key_b) + "-" + Hex8(Fnv1a32(pair)) + ".smatch");
}

Status FeatureStore::PutFeatures(std::string_view image_key, const ImageFeatures& f) const {
  const std::filesystem::path path = FeaturePath(image_key);
  SOFFIT_RETURN_IF_ERROR(MakeFolder(path.parent_path()));
  return WriteImageFeatures(path, f);
}

Result<ImageFeatures> FeatureStore::GetFeatures(std::string_view image_key,
                                                uint64_t fingerprint) const {
  const std::filesystem::path path = FeaturePath(image_key);
  Result<ImageFeatures> f = ReadImageFeatures(path);
  if (!f.ok()) return f.status();
  if (f->options_fingerprint != fingerprint) {
    return Status::NotFound(path.string() + ": stale (extracted with other matching options)");
  }
  return f;
}

Result<PairMatch> FeatureStore::PutMatch(std::string_view key_a, std::string_view key_b,
                                         const PairMatch& match) const {
  const std::filesystem::path path = MatchPath(key_a, key_b);
  SOFFIT_RETURN_IF_ERROR(MakeFolder(path.parent_path()));
  const std::string bytes = EncodePairMatch(match);
  SOFFIT_RETURN_IF_ERROR(WriteFileAtomically(path, bytes));
  return DecodePairMatch(bytes, path.string());
}

Result<PairMatch> FeatureStore::GetMatch(std::string_view key_a, std::string_view key_b,
                                         uint64_t fingerprint) const {
  const std::filesystem::path path = MatchPath(key_a, key_b);
  Result<PairMatch> m = ReadPairMatch(path);
  if (!m.ok()) return m.status();
  if (m->options_fingerprint != fingerprint) {
    return Status::NotFound(path.string() + ": stale (matched with other options)");
  }
  return m;
}

}  // namespace soffit
