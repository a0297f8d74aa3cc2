// The pyramid outputs every image-producing subcommand offers (pyramid, render, mosaic):
// which formats, their compression and tiling, and the sinks that write them.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "io/pyramid_sink.h"

namespace soffit {

struct OutputOptions {
  std::string formats = "tiff,dzi";   // comma-separated: tiff, dzi
  int tile_size = 256;                // TIFF tiles
  std::string compression = "jpeg";   // TIFF: jpeg, deflate, zstd, none
  int quality = 85;                   // JPEG quality, TIFF and DZI
  std::string tiff_layout = "chain";  // chain, subifd
  std::string bigtiff = "auto";       // auto, yes, no
  int dzi_tile_size = 254;
  int dzi_overlap = 1;
  std::string dzi_format = "jpeg";    // jpeg, png
  bool tiff_flat = false;             // level 0 only (set by commands that offer --flat)
  // The producer's order: stripes of this many pixels (TiffPyramidOptions::level0_stripe).
  int64_t tiff_level0_stripe = 0;

  bool tiff() const;
  bool dzi() const;
};

void AddOutputOptions(CLI::App* cmd, OutputOptions* options);

// Throws StatusError for an unknown format name.
void CheckOutputOptions(const OutputOptions& options);

// The output base path without a .tif/.tiff/.dzi extension, so "-o out", "-o out.tif" and
// "-o out.dzi" all name out.tif and out.dzi.
std::filesystem::path OutputBase(const std::filesystem::path& o);

// One writer per requested format: BASE.tif and BASE.dzi (+ BASE_files/).
// `dzi_staged_bytes`: the Deep Zoom writer's seam staging cap (DziOptions::max_staged_bytes,
// memory the caller's plan sets aside; 0: no staging).
std::vector<std::unique_ptr<PyramidSink>> MakeSinks(const std::filesystem::path& base,
                                                    const OutputOptions& options,
                                                    int64_t dzi_staged_bytes = 0);

}  // namespace soffit
