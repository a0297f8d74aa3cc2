// Every knob of the synthetic survey generator, and the named presets.
//
// A synthetic survey is a pure function of one SynthParams (seed included): truth/truth.json
// stores the whole struct, and LoadSynthTruth() rebuilds the identical scene from it. So a new
// field needs a default that reproduces the old behaviour, and an entry in ToJson/FromJson.
//
// Thread safety: a plain value.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "io/status.h"

namespace soffit {

struct SynthParams {
  std::string preset = "tiny";  // the preset the values started from (for the summary only)
  uint64_t seed = 1;

  // Capture layout. Strips run along the span (world x = plane u); the rig carries `cameras`
  // cameras side by side across the span and drives the strips back and forth.
  int strips = 2;
  int frames = 3;  // rig instants per strip, near-duplicates not counted
  int cameras = 2;
  int width = 640;  // image size, pixels
  int height = 480;
  double gsd_mm = 0.5;         // nominal ground sample distance of the images and the canvas
  double hfov_deg = 64.0;      // horizontal field of view of the pinhole; sets the distance
  double overlap = 0.70;       // area overlap of consecutive instants along a strip
  double side_overlap = 0.30;  // area overlap of neighbouring cameras, in the rig and across strips
  double k1 = -0.08;           // radial distortion of the lenses (each camera varies a little)
  double k2 = 0.02;

  // Capture imperfections.
  int duplicates = 1;            // extra near-duplicate rig instants (the truck paused)
  int blurred = 1;               // rig instants with motion blur along the track
  double exposure_drift = 0.08;  // standard deviation of the log exposure gain
  double white_balance_drift = 0.03;
  double vignetting = 0.30;      // brightness lost at the image corners
  double sensor_noise = 1.0;     // scale of the shot + read noise model (0 = none)
  double jitter_along = 0.03;    // along-track spacing jitter, as a fraction of the step
  double pose_wobble_m = 0.01;   // true rig deviation from the ideal path, across and up
  double pose_wobble_deg = 0.3;  // true rig attitude deviation

  // Rough-pose noise written to survey.json (one sigma); the truth is in truth/.
  double rough_sigma_along_m = 0.20;
  double rough_sigma_across_m = 0.03;
  double rough_sigma_up_m = 0.03;
  double rough_sigma_deg = 1.0;

  // Surface.
  double crack_density = 0.6;     // crack networks per square metre of plane
  int min_cracks = 3;             // at least this many, however small the plane
  double marker_spacing_m = 1.5;  // one circular target per cell of this size (some cells empty)
  double marker_diameter_m = 0.06;
  int bevels = 2;               // chamfered structure edges along the span
  double board_width_m = 0.15;  // formwork board width (board joints run along the span)

  // Images.
  std::string format = "jpg";  // "jpg" or "png"
  int jpeg_quality = 92;

  // Rejects values the generator cannot honour; messages name the command-line flag.
  Status Check() const;

  std::string image_extension() const { return format == "png" ? ".png" : ".jpg"; }
};

// The named presets: "tiny" (about a dozen 640x480 images; unit tests), "demo" (about 100
// images of 3000x2000, a canvas of about 165 megapixels), "large" (1,000+ images, over a
// gigapixel of canvas; stress runs).
Result<SynthParams> SynthPreset(const std::string& name);

nlohmann::json SynthParamsToJson(const SynthParams& params);
// Fields missing from `j` keep their defaults, so older truth files still load.
Result<SynthParams> SynthParamsFromJson(const nlohmann::json& j);

}  // namespace soffit
