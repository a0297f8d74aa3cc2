#include "engine/match/match_file.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <system_error>

#include "engine/match/binary_codec.h"
#include "io/atomic_file.h"

namespace soffit {
namespace {

constexpr char kMagic[8] = {'S', 'O', 'F', 'F', 'M', 'C', 'H', '\0'};
constexpr uint32_t kMaxLevelStats = 16;
constexpr uint32_t kMaxFailureBytes = 4096;
constexpr uint64_t kLevelBytes = 36;
constexpr uint64_t kPairBytes = 20;

Status Bad(const std::string& name, const std::string& what) {
  return Status::Invalid(name + ": " + what);
}

}  // namespace

std::string EncodePairMatch(const PairMatch& m) {
  ByteWriter w;
  w.Bytes(kMagic, sizeof(kMagic));
  w.U32(kMatchFileVersion);
  w.U64(m.options_fingerprint);
  w.U8(m.ok ? 1 : 0);
  w.U8(static_cast<uint8_t>(m.seed));
  w.U16(0);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) w.F64(m.a_from_b(r, c));
  }
  w.U32(static_cast<uint32_t>(m.tentative));
  w.F64(m.inlier_ratio);
  w.F64(m.rms_px);
  const uint32_t level_count =
      std::min<uint32_t>(kMaxLevelStats, static_cast<uint32_t>(m.levels.size()));
  w.U32(level_count);
  for (uint32_t i = 0; i < level_count; ++i) {
    const LevelStats& s = m.levels[i];
    w.I32(s.level);
    w.U8(static_cast<uint8_t>(s.method));
    w.U8(s.accepted ? 1 : 0);
    w.U16(0);
    w.F64(s.scale);
    w.U32(static_cast<uint32_t>(s.tentative));
    w.U32(static_cast<uint32_t>(s.inliers));
    w.F64(s.rms_px);
    w.I32(s.search_radius);
  }
  w.U32(static_cast<uint32_t>(m.pairs.size()));
  for (const PointPair& p : m.pairs) {
    w.F32(static_cast<float>(p.point_in_a.x()));
    w.F32(static_cast<float>(p.point_in_a.y()));
    w.F32(static_cast<float>(p.point_in_b.x()));
    w.F32(static_cast<float>(p.point_in_b.y()));
    w.F32(p.ncc);
  }
  const std::string failure = m.failure.substr(0, kMaxFailureBytes);
  w.U32(static_cast<uint32_t>(failure.size()));
  w.Bytes(failure.data(), failure.size());
  w.U32(Crc32(w.bytes()));
  return std::move(w.mutable_bytes());
}

Result<PairMatch> DecodePairMatch(std::string_view bytes, const std::string& name) {
  ByteReader r(bytes);
  char magic[8];
  if (!r.Bytes(magic, sizeof(magic)) || std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) {
    return Bad(name, "not a soffit match file (bad magic)");
  }
  uint32_t version = 0;
  if (!r.U32(&version)) return Bad(name, "truncated match file (no version)");
  if (version != kMatchFileVersion) {
    return Bad(name, "match file version " + std::to_string(version) +
                         " is not supported (this build reads version " +
                         std::to_string(kMatchFileVersion) + ")");
  }
  // The checksum first: past it every field is as written, and only sizes need checking.
  if (bytes.size() < 4) return Bad(name, "truncated match file");
  uint32_t stored_crc = 0;
  ByteReader(bytes.substr(bytes.size() - 4)).U32(&stored_crc);
  if (Crc32(bytes.substr(0, bytes.size() - 4)) != stored_crc) {
    return Bad(name, "match file checksum mismatch (truncated or corrupt)");
  }
  PairMatch m;
  uint8_t ok = 0, seed = 0;
  uint16_t zero = 0;
  uint32_t tentative = 0, level_count = 0;
  bool read = r.U64(&m.options_fingerprint) && r.U8(&ok) && r.U8(&seed) && r.U16(&zero);
  for (int i = 0; i < 9 && read; ++i) read = r.F64(&m.a_from_b(i / 3, i % 3));
  read = read && r.U32(&tentative) && r.F64(&m.inlier_ratio) && r.F64(&m.rms_px) &&
         r.U32(&level_count);
  if (!read) return Bad(name, "truncated match file (header)");
  if (ok > 1 || seed > static_cast<uint8_t>(MatchSeed::kPredicted) ||
      level_count > kMaxLevelStats) {
    return Bad(name, "bad field in match file header");
  }
  m.ok = ok == 1;
  m.seed = static_cast<MatchSeed>(seed);
  m.tentative = static_cast<int>(tentative);
  if (r.remaining() < level_count * kLevelBytes) return Bad(name, "truncated match file (levels)");
  m.levels.resize(level_count);
  for (LevelStats& s : m.levels) {
    uint8_t method = 0, accepted = 0;
    uint32_t t = 0, in = 0;
    (void)(r.I32(&s.level) && r.U8(&method) && r.U8(&accepted) && r.U16(&zero) && r.F64(&s.scale) &&
           r.U32(&t) && r.U32(&in) && r.F64(&s.rms_px) && r.I32(&s.search_radius));
    if (method < 1 || method > 2 || accepted > 1)
      return Bad(name, "bad level record in match file");
    s.method = static_cast<LevelMethod>(method);
    s.accepted = accepted == 1;
    s.tentative = static_cast<int>(t);
    s.inliers = static_cast<int>(in);
  }
  uint32_t pair_count = 0;
  if (!r.U32(&pair_count) || r.remaining() < uint64_t{pair_count} * kPairBytes + 8) {
    return Bad(name, "truncated match file (pairs)");
  }
  m.pairs.resize(pair_count);
  for (PointPair& p : m.pairs) {
    float ax = 0, ay = 0, bx = 0, by = 0;
    (void)(r.F32(&ax) && r.F32(&ay) && r.F32(&bx) && r.F32(&by) && r.F32(&p.ncc));
    p.point_in_a = Eigen::Vector2d(ax, ay);
    p.point_in_b = Eigen::Vector2d(bx, by);
  }
  m.inliers = static_cast<int>(pair_count);
  uint32_t failure_size = 0;
  if (!r.U32(&failure_size) || failure_size > kMaxFailureBytes ||
      r.remaining() != uint64_t{failure_size} + 4) {
    return Bad(name, "match file size does not match its contents (truncated or corrupt)");
  }
  m.failure.resize(failure_size);
  (void)r.Bytes(m.failure.data(), failure_size);
  if (!m.a_from_b.allFinite()) return Bad(name, "non-finite homography in match file");
  return m;
}

Status WritePairMatch(const std::filesystem::path& path, const PairMatch& match) {
  return WriteFileAtomically(path, EncodePairMatch(match));
}

Result<PairMatch> ReadPairMatch(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return Status::NotFound(path.string() + ": no such match file");
  }
  Result<std::string> bytes = ReadSmallFile(path);
  if (!bytes.ok()) return bytes.status();
  return DecodePairMatch(*bytes, path.string());
}

}  // namespace soffit
