// The on-disk form of one image's ImageFeatures (".sfeat"), version 1.
//
// All integers and floats little-endian, no padding:
//   char[8]  magic "SOFFEAT\0"
//   u32      version (1)
//   u32      width, u32 height          full-resolution image size
//   u32      levels                     L, 1..8
//   f64      downscale
//   u64      options fingerprint        MatchOptions::FeatureFingerprint()
//   u32      sift count N
//   u32      descriptor size (128)
//   u32[L]   corner count per level, level 0 first
//   N x {f32 x, f32 y, f32 size, f32 angle, f32 response, i32 octave}   coarsest-level pixels
//   N x u8[128]                         SIFT descriptors
//   per level: count x {f32 x, f32 y}   corners in that level's pixels
//   u32      CRC-32 of every byte before it
// The reader checks the magic, the version, that the counts add up to exactly the file's size
// and the checksum, so a truncated, padded or bit-flipped file is reported, never half-read.
//
// Writes go through AtomicFile: a file under the final name is always complete.
// Thread safety: reentrant; distinct files may be written concurrently.
#pragma once

#include <filesystem>
#include <string>

#include "engine/match/image_features.h"
#include "io/status.h"

namespace soffit {

constexpr uint32_t kFeatureFileVersion = 1;

std::string EncodeImageFeatures(const ImageFeatures& features);
// `name` prefixes error messages (the file's path).
Result<ImageFeatures> DecodeImageFeatures(std::string_view bytes, const std::string& name);

Status WriteImageFeatures(const std::filesystem::path& path, const ImageFeatures& features);
// NotFound when the file is missing; Invalid, naming the file, when it is not a valid
// feature file of this version.
Result<ImageFeatures> ReadImageFeatures(const std::filesystem::path& path);

}  // namespace soffit
