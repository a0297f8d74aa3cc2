#include "engine/match/feature_file.h"

#include <cmath>
#include <cstring>
#include <system_error>

#include "engine/match/binary_codec.h"
#include "io/atomic_file.h"

namespace soffit {
namespace {

constexpr char kMagic[8] = {'S', 'O', 'F', 'F', 'E', 'A', 'T', '\0'};
constexpr uint64_t kKeypointBytes = 24;
constexpr uint64_t kCornerBytes = 8;
constexpr int kMaxLevels = 8;

Status Bad(const std::string& name, const std::string& what) {
  return Status::Invalid(name + ": " + what);
}

}  // namespace

std::string EncodeImageFeatures(const ImageFeatures& f) {
  ByteWriter w;
  w.Bytes(kMagic, sizeof(kMagic));
  w.U32(kFeatureFileVersion);
  w.U32(static_cast<uint32_t>(f.width));
  w.U32(static_cast<uint32_t>(f.height));
  w.U32(static_cast<uint32_t>(f.corners.size()));
  w.F64(f.downscale);
  w.U64(f.options_fingerprint);
  w.U32(static_cast<uint32_t>(f.sift.size()));
  w.U32(kSiftDescriptorSize);
  for (const auto& level : f.corners) w.U32(static_cast<uint32_t>(level.size()));
  for (const SiftKeypoint& k : f.sift) {
    w.F32(k.x);
    w.F32(k.y);
    w.F32(k.size);
    w.F32(k.angle);
    w.F32(k.response);
    w.I32(k.octave);
  }
  for (const SiftDescriptor& d : f.descriptors) w.Bytes(d.data(), d.size());
  for (const auto& level : f.corners) {
    for (const Eigen::Vector2f& c : level) {
      w.F32(c.x());
      w.F32(c.y());
    }
  }
  w.U32(Crc32(w.bytes()));
  return std::move(w.mutable_bytes());
}

Result<ImageFeatures> DecodeImageFeatures(std::string_view bytes, const std::string& name) {
  ByteReader r(bytes);
  char magic[8];
  if (!r.Bytes(magic, sizeof(magic)) || std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) {
    return Bad(name, "not a soffit feature file (bad magic)");
  }
  uint32_t version = 0;
  if (!r.U32(&version)) return Bad(name, "truncated feature file (no version)");
  if (version != kFeatureFileVersion) {
    return Bad(name, "feature file version " + std::to_string(version) +
                         " is not supported (this build reads version " +
                         std::to_string(kFeatureFileVersion) + ")");
  }
  ImageFeatures f;
  uint32_t width, height, levels, sift_count, descriptor_size;
  if (!r.U32(&width) || !r.U32(&height) || !r.U32(&levels) || !r.F64(&f.downscale) ||
      !r.U64(&f.options_fingerprint) || !r.U32(&sift_count) || !r.U32(&descriptor_size)) {
    return Bad(name, "truncated feature file (header)");
  }
  if (levels < 1 || levels > kMaxLevels) {
    return Bad(name, "bad level count " + std::to_string(levels) + " in feature file");
  }
  if (descriptor_size != kSiftDescriptorSize) {
    return Bad(name, "bad descriptor size " + std::to_string(descriptor_size));
  }
  if (width == 0 || height == 0 || width > (1u << 30) || height > (1u << 30) ||
      !std::isfinite(f.downscale) || f.downscale <= 1) {
    return Bad(name, "bad image size or downscale in feature file header");
  }
  std::vector<uint32_t> corner_counts(levels);
  for (uint32_t& c : corner_counts) {
    if (!r.U32(&c)) return Bad(name, "truncated feature file (header)");
  }
  // Counts are checked against the size before anything is allocated, so a corrupt count
  // cannot make the reader ask for gigabytes.
  uint64_t expected = r.position() + uint64_t{sift_count} * (kKeypointBytes + kSiftDescriptorSize);
  for (uint32_t c : corner_counts) expected += uint64_t{c} * kCornerBytes;
  expected += 4;
  if (expected != bytes.size()) {
    return Bad(name, "feature file is " + std::to_string(bytes.size()) +
                         " bytes but its header describes " + std::to_string(expected) +
                         " (truncated or corrupt)");
  }
  uint32_t stored_crc = 0;
  ByteReader(bytes.substr(bytes.size() - 4)).U32(&stored_crc);
  if (Crc32(bytes.substr(0, bytes.size() - 4)) != stored_crc) {
    return Bad(name, "feature file checksum mismatch (corrupt)");
  }
  f.width = static_cast<int>(width);
  f.height = static_cast<int>(height);
  f.levels = static_cast<int>(levels);
  f.sift.resize(sift_count);
  f.descriptors.resize(sift_count);
  for (SiftKeypoint& k : f.sift) {
    (void)(r.F32(&k.x) && r.F32(&k.y) && r.F32(&k.size) && r.F32(&k.angle) && r.F32(&k.response) &&
           r.I32(&k.octave));
  }
  for (SiftDescriptor& d : f.descriptors) (void)r.Bytes(d.data(), d.size());
  f.corners.resize(levels);
  for (uint32_t l = 0; l < levels; ++l) {
    f.corners[l].resize(corner_counts[l]);
    for (Eigen::Vector2f& c : f.corners[l]) (void)(r.F32(&c.x()) && r.F32(&c.y()));
  }
  return f;
}

Status WriteImageFeatures(const std::filesystem::path& path, const ImageFeatures& features) {
  return WriteFileAtomically(path, EncodeImageFeatures(features));
}

Result<ImageFeatures> ReadImageFeatures(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return Status::NotFound(path.string() + ": no such feature file");
  }
  Result<std::string> bytes = ReadSmallFile(path);
  if (!bytes.ok()) return bytes.status();
  return DecodeImageFeatures(*bytes, path.string());
}

}  // namespace soffit
