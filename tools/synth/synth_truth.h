// The ground truth of a synthetic survey: writing DIR/truth/ and reading it back.
//
// Files (the format is documented in docs/synthetic-survey.md; kSynthTruthVersion counts its
// revisions):
//   truth/truth.json    the index: format, version, the full SynthParams (seed included), the
//                       canvas, counts, the blurred and near-duplicate frames, file names
//   truth/images.json   per image: true rig and camera poses, canvas_from_image, exposure,
//                       white balance, vignetting, blur, near-duplicate link
//   truth/markers.json  marker centres on the plane, in the world and on the canvas
//   truth/cracks.json   crack polylines in plane metres and canvas pixels, with widths
//   truth/lines.json    structure lines in the world and on the canvas
// truth.json is written last, each file atomically, so a truth.json on disk means a
// complete truth folder.
//
// The pixels of the truth (texture, crack mask) are not stored: LoadSynthTruth() rebuilds the
// scene from the stored parameters, and synth_canvas_render.h renders any rectangle of it.
//
// Thread safety: free functions without shared state.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "io/canvas.h"
#include "io/pose.h"
#include "io/status.h"
#include "tools/synth/synth_scene.h"

namespace soffit {

constexpr int kSynthTruthVersion = 1;
constexpr const char* kSynthTruthFormat = "soffit-synth-truth";

struct SynthImageTruth {
  int index = 0;
  std::string path;  // as in survey.json
  int camera = 0;
  int strip = 0;
  int order = 0;
  Pose world_from_rig;
  Pose world_from_camera;
  Eigen::Matrix3d canvas_from_image = Eigen::Matrix3d::Identity();  // undistorted pixels
  double gain = 1;
  Eigen::Vector3d white_balance = Eigen::Vector3d::Ones();
  double vignetting = 0;
  double blur_px = 0;     // > 0: motion-blurred along image x by this many pixels
  int duplicate_of = -1;  // image index this frame nearly repeats, or -1
};

struct SynthTruth {
  SynthParams params;
  SynthScene scene;  // rebuilt from params
  CanvasGeometry canvas;
  std::vector<SynthImageTruth> images;  // read from truth/images.json
};

// The per-image truth of a layout, as written to images.json.
std::vector<SynthImageTruth> ImageTruthOf(const SynthLayout& layout);

// Writes the truth files of `scene` into `truth_dir` (which must exist).
Status WriteSynthTruth(const SynthScene& scene, const std::filesystem::path& truth_dir);

// Reads `path` (a survey folder, its truth/ folder, or truth.json itself), rebuilds the scene
// from the stored parameters and checks it matches the stored canvas and images (a mismatch
// means the truth was written by an incompatible build of soffit).
Result<SynthTruth> LoadSynthTruth(const std::filesystem::path& path);

}  // namespace soffit
