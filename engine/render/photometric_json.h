// The photometric model's file (`OUT.photometric.json`, docs/rendering.md): written next to a
// render's output so a second render of the same survey reuses it instead of estimating again.
//
// Format "soffit-photometric", version 1: `fingerprint` (PhotometricFingerprint: what the
// model was estimated from), `cameras` [{index, id, vignetting: [b1, b2, b3],
// corner_attenuation}], `images` [{index, path, gain: [r, g, b]}], and the estimation's
// `summary`. Numbers are written so they read back to the same bits. Every rejection names the
// file and the field (io/json_reader.h).
//
// Thread safety: free functions without shared state.
#pragma once

#include <filesystem>
#include <string>

#include "engine/render/photometric.h"
#include "io/status.h"

namespace soffit {

constexpr const char* kPhotometricFormat = "soffit-photometric";
constexpr int kPhotometricFormatVersion = 1;

struct StoredPhotometric {
  PhotometricModel model;
  std::string fingerprint;
  PhotometricSummary summary;
};

std::string PhotometricToJson(const StoredPhotometric& stored, const Alignment& alignment,
                              const std::vector<Camera>& cameras);
// Writes atomically (io/atomic_file.h).
Status SavePhotometric(const StoredPhotometric& stored, const Alignment& alignment,
                       const std::vector<Camera>& cameras, const std::filesystem::path& path);
// Reads a model for `images` alignment images and `cameras` cameras (a file of another shape
// is an error naming the field).
Result<StoredPhotometric> ParsePhotometric(const std::string& text, const std::string& name,
                                           int images, int cameras);
Result<StoredPhotometric> LoadPhotometric(const std::filesystem::path& path, int images,
                                          int cameras);

}  // namespace soffit
