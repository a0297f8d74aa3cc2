// The survey: what was photographed, with what, from where. The in-memory form of survey.json
// (docs/survey-format.md) and of the folder input form.
//
// Ownership: a Survey is a plain value; it owns its strings and vectors. It holds no pixels:
// images are referred to by path and read on demand. Thread safety: safe to share read-only.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/camera.h"
#include "io/pose.h"

namespace soffit {

constexpr int kSurveyFormatVersion = 1;

// A rough rig pose from GNSS/odometry with its one-sigma uncertainty.
struct PoseEstimate {
  Pose world_from_rig;
  Eigen::Vector3d sigma_position_m = Eigen::Vector3d::Constant(0.1);
  Eigen::Vector3d sigma_rpy_deg = Eigen::Vector3d::Constant(1.0);
};

struct SurveyImage {
  std::string path;               // as written in the manifest (relative to it, or absolute)
  std::filesystem::path file;     // resolved against the manifest's folder
  int camera = 0;                 // index into Survey::cameras
  int strip = 0;                  // strip id; strips are neighbours when their ids differ by 1
  int order = 0;                  // capture order within the strip; one instant of the rig
  std::optional<PoseEstimate> rough_pose;  // absent in the folder form
};

// A planar patch of the surface. (u, v) are metres along u_axis and v_axis from origin.
struct Plane {
  std::string id;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d u_axis = Eigen::Vector3d::UnitX();
  Eigen::Vector3d v_axis = Eigen::Vector3d::UnitY();
  double u_min = 0, u_max = 0, v_min = 0, v_max = 0;  // extent, metres

  Eigen::Vector3d normal() const { return u_axis.cross(v_axis); }
  Eigen::Vector3d PointAt(double u, double v) const { return origin + u * u_axis + v * v_axis; }
  Eigen::Vector2d UvOf(const Eigen::Vector3d& p) const {
    return {(p - origin).dot(u_axis), (p - origin).dot(v_axis)};
  }
};

// A straight structural edge (a beam bevel, a joint) as a 3D segment in metres.
struct StructureLine {
  std::string id;
  Eigen::Vector3d from = Eigen::Vector3d::Zero();
  Eigen::Vector3d to = Eigen::Vector3d::Zero();
};

// A surveyed target (e.g. a printed circular marker) with its total-station position.
struct Marker {
  std::string id;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double diameter_m = 0;  // 0 when unknown
};

struct OutputSettings {
  double gsd_mm = 0.5;  // ground sample distance of the canvas, millimetres per pixel
  int tile_size = 256;
};

struct Survey {
  std::string name;
  std::filesystem::path manifest;  // survey.json, or the folder for the folder form
  std::vector<Camera> cameras;
  std::vector<SurveyImage> images;
  std::vector<Plane> planes;       // planes[0] is the canvas plane
  std::vector<StructureLine> lines;
  std::vector<Marker> markers;
  OutputSettings output;

  bool has_poses() const;        // every image has a rough pose and there is a plane
  int strip_count() const;       // number of distinct strip ids
  std::vector<int> strip_ids() const;  // sorted distinct strip ids
  int CameraIndex(const std::string& id) const;  // -1 when unknown
};

}  // namespace soffit
