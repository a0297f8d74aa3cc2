// The on-disk form of one pair's PairMatch (".smatch"), version 1: the homography, the
// statistics and the full-resolution inlier point pairs the bundle adjustment reads.
//
// All integers and floats little-endian, no padding:
//   char[8]  magic "SOFFMCH\0"
//   u32      version (1)
//   u64      options fingerprint        MatchOptions::MatchFingerprint()
//   u8       ok, u8 seed (MatchSeed), u16 zero
//   f64[9]   a_from_b, row-major
//   u32      tentative
//   f64      inlier ratio, f64 rms_px
//   u32      level count M (<= 16)
//   M x {i32 level, u8 method, u8 accepted, u16 zero, f64 scale, u32 tentative,
//        u32 inliers, f64 rms_px, i32 search radius}                         36 bytes each
//   u32      pair count P (== inliers)
//   P x {f32 ax, f32 ay, f32 bx, f32 by, f32 ncc}   full-resolution pixels     20 bytes each
//   u32      failure length F (<= 4096), F bytes of UTF-8
//   u32      CRC-32 of every byte before it
// f32 coordinates keep better than 1/200 pixel on images up to 65536 pixels wide.
// The reader checks magic, version, sizes and checksum, and reports any mismatch naming the
// file. Writes go through AtomicFile.
// Thread safety: reentrant.
#pragma once

#include <filesystem>
#include <string>

#include "engine/match/pair_match.h"
#include "io/status.h"

namespace soffit {

constexpr uint32_t kMatchFileVersion = 1;

std::string EncodePairMatch(const PairMatch& match);
Result<PairMatch> DecodePairMatch(std::string_view bytes, const std::string& name);

Status WritePairMatch(const std::filesystem::path& path, const PairMatch& match);
// NotFound when missing; Invalid, naming the file, when not a valid match file.
Result<PairMatch> ReadPairMatch(const std::filesystem::path& path);

}  // namespace soffit
