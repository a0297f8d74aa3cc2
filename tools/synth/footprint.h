// Image footprints on a plane: where a camera's frame lands on the surface, and how much two
// footprints overlap. The generator uses them to space its frames; tests and the frame
// selector check overlap ratios with them.
//
// Thread safety: pure functions.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "io/camera.h"
#include "io/pose.h"
#include "io/survey.h"

namespace soffit {

// The frame's border (pixel-centre rectangle [0, w-1] x [0, h-1], distorted pixels) traced
// onto the plane with `samples_per_side` points per side, as (u, v). Empty if some border
// ray misses the plane.
std::vector<Eigen::Vector2d> FootprintOutline(const Camera& camera, const Pose& world_from_camera,
                                              const Plane& plane, int samples_per_side = 16);

// True when the plane point projects inside the frame of `camera` at `world_from_camera`.
bool FrameSees(const Camera& camera, const Pose& world_from_camera,
               const Eigen::Vector3d& p_in_world);

// Area of footprint A that footprint B also covers, as a fraction of A's area, estimated on
// a grid x grid lattice of plane points over A's bounding box (error about 1 / grid).
double FootprintOverlap(const Camera& camera_a, const Pose& world_from_camera_a,
                        const Camera& camera_b, const Pose& world_from_camera_b, const Plane& plane,
                        int grid = 96);

}  // namespace soffit
