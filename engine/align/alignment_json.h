// Reading, validating and writing alignment.json (docs/alignment-format.md), the file form of
// an Alignment.
//
// Every rejection is one line naming the file, the JSON field path and the fault, e.g.
//   alignment.json: images[3].canvas_from_image: expected 9 numbers, got 8
// Doubles are written in the shortest form that reads back to the same bits, so a save and a
// load reproduce every number exactly. Poses are stored as a rotation matrix (authoritative)
// with roll/pitch/yaw alongside for people; a hand-edited file may give either, and when it
// gives both they must agree.
//
// What the file does not keep: the canvas_from_image of an unplaced image (it has none worth
// keeping; it loads as the identity).
//
// Thread safety: free functions without shared state. Memory: the whole document is held
// while parsing (about 1 KiB per image), as for survey.json.
#pragma once

#include <filesystem>
#include <string>

#include "engine/align/alignment.h"
#include "io/status.h"

namespace soffit {

// Parses and validates alignment.json. The file must be format kAlignmentFormat, version 1 to
// kAlignmentFormatVersion.
Result<Alignment> LoadAlignment(const std::filesystem::path& path);
// The same for a document held in memory; `name_for_errors` stands in for the file.
Result<Alignment> ParseAlignment(const std::string& text,
                                 const std::filesystem::path& name_for_errors);

// Checks what a parse cannot: consistent placed/reason and used/dropped, poses present exactly
// when `posed`, proper rotations, normalised invertible homographies, a usable canvas, pair
// indices in range. Errors are phrased "NAME: FIELD: message" with `name_for_errors` as NAME.
Status ValidateAlignment(const Alignment& alignment, const std::string& name_for_errors);

// Serialises to the current format version. The alignment must pass ValidateAlignment.
std::string AlignmentToJson(const Alignment& alignment);
// Validates, then writes through a temporary file and a rename (io/atomic_file.h), so a crash
// never leaves half a file under `path`. An alignment that fails validation is not written:
// the result is kInternal, because it means the aligner produced something it cannot read.
Status SaveAlignment(const Alignment& alignment, const std::filesystem::path& path);

}  // namespace soffit
