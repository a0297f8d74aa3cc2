// The capture side of a synthetic survey: the rig's cameras, where the rig truly was at each
// instant, what its odometry said (the rough poses), and each image's exposure and defects.
//
// Geometry (docs/synthetic-survey.md): world z is up; the soffit is the plane z = distance
// above the rig's nominal path, with u = world x along the span and v = world y across it.
// The rig keeps identity attitude (camera z = world +z, image x ~ +u, image y ~ +v) and
// drives `strips` strips along u, back and forth: even strips towards +u, odd strips towards
// -u, order 0 first. Cameras sit side by side along v. Spacing is solved from the true
// footprints so consecutive instants overlap by `overlap` and neighbouring cameras (in the
// rig, and the facing cameras of neighbouring strips) by `side_overlap`.
//
// Images are indexed in capture order: instant by instant, camera by camera within an
// instant. A near-duplicate instant follows the instant it repeats (orders are renumbered, so
// a strip has frames + its duplicates orders).
//
// Thread safety: immutable after Create(); safe to share read-only. Memory: O(images).
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "io/camera.h"
#include "io/canvas.h"
#include "io/pose.h"
#include "io/status.h"
#include "io/survey.h"
#include "tools/synth/synth_params.h"

namespace soffit {

class SynthSurface;

struct SynthInstant {
  int strip = 0;
  int order = 0;
  Pose world_from_rig;    // the truth
  PoseEstimate rough;     // what survey.json says
  double log_gain = 0;    // exposure drift shared by the instant's cameras
  double blur_px = 0;     // motion blur length along image x; 0 = sharp
  int duplicate_of = -1;  // the instant this one nearly repeats, or -1
};

struct SynthImage {
  int instant = 0;
  int camera = 0;
  std::string path;  // relative to survey.json, e.g. images/s00_f000_c0.jpg
  double gain = 1;   // exposure gain (1 = the truth texture's exposure)
  Eigen::Vector3d white_balance = Eigen::Vector3d::Ones();  // per-channel gain on top
  double vignetting = 0;                                    // brightness lost at the corners
  uint64_t noise_seed = 0;  // sensor noise stream (from seed and image index)
};

class SynthLayout {
 public:
  static Result<SynthLayout> Create(const SynthParams& params);

  const SynthParams& params() const { return params_; }
  const std::vector<Camera>& cameras() const { return cameras_; }
  const std::vector<SynthInstant>& instants() const { return instants_; }
  const std::vector<SynthImage>& images() const { return images_; }
  const Plane& plane() const { return plane_; }  // with the extent of all footprints
  const CanvasGeometry& canvas() const { return canvas_; }

  double distance_m() const { return distance_m_; }  // nominal camera-to-soffit distance
  double step_m() const { return step_m_; }          // along-track spacing of instants
  double baseline_m() const { return baseline_m_; }  // spacing of the rig's cameras
  double strip_spacing_m() const { return strip_spacing_m_; }

  const SynthInstant& instant_of(int image) const { return instants_[images_[image].instant]; }
  Pose TrueWorldFromCamera(int image) const;
  // The image whose instant this image's instant nearly repeats, same camera; -1 if none.
  int DuplicateOfImage(int image) const;
  // canvas_from_image of the truth: maps undistorted pixels of the image to canvas pixels.
  Eigen::Matrix3d TrueCanvasFromImage(int image) const;

  // The manifest: cameras, images with rough poses, the plane, the surface's structure lines
  // and markers, output at the nominal GSD with 256-pixel tiles. Image files are resolved
  // against `manifest`'s folder.
  Survey MakeSurvey(const SynthSurface& surface, const std::filesystem::path& manifest) const;

 private:
  SynthParams params_;
  std::vector<Camera> cameras_;
  std::vector<SynthInstant> instants_;
  std::vector<SynthImage> images_;
  std::vector<int> first_image_of_instant_;
  Plane plane_;
  CanvasGeometry canvas_;
  double distance_m_ = 0, step_m_ = 0, baseline_m_ = 0, strip_spacing_m_ = 0;
};

}  // namespace soffit
