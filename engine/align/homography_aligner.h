// Alignment without poses (the folder form): one canvas_from_image homography per image.
//
// The images are first placed by chaining pairwise rigid motions (fitted to each pair's
// points; a homography fitted to distorted photos compounds the distortion's scale along a
// strip) along a maximum spanning tree of the match graph (most inliers first), from the
// reference image (the first image of the reference strip). Then, when the global level is selected, one sparse least-squares problem
// refines every homography against every admitted match, with a prior on each frame
// (cost_functions.h HomographyFramePriorCost): about its image centre, the homography of a
// pinhole nearly square-on to a plane is a similarity up to second order in its tilt, with a
// perspective of tilt / focal length. So shear and aspect there are held tightly
// (frame_shape_sigma) and perspective loosely (frame_perspective_sigma), which leaves each
// true frame nearly free while fixing what no match observes: the projective freedom of the
// whole canvas (its mean tilt, shear and aspect). The reference image's local map at its
// centre is held to the identity and its corner's place fixed, which set the canvas's scale,
// rotation and origin. (The crack-detection paper's distortion term, Eqs. 4-6, which this
// replaces, is taken about pixel (0, 0) and pulls every frame to unit scale and no
// perspective; on the demo survey it bent the strips by several pixels: docs/alignment.md.)
// The folder form knows no lens, so the global solve also estimates a radial lens per camera
// (k1, k2, optionally the distortion centre; AlignOptions::lens_terms, lens_centre), in steps:
// the homographies first, then the lens. The result's `lenses` records it (a camera whose
// calibration the survey gives is undistorted by the matcher, and its lens held at none), and
// every canvas_from_image maps pixels undistorted by it (alignment.h AlignedCamera). Pairs
// whose residual stays high are dropped, but never one whose drop would cut the match graph.
// The canvas is in the reference image's pixels; its plane is nominal (the survey's GSD only
// names a pixel size), so the result is true up to a similarity, and, with the camera's
// pixel aspect ratio unknown, up to a stretch of the canvas by that aspect.
// Thread safety: reentrant.
#pragma once

#include "engine/align/align_options.h"
#include "engine/align/alignment.h"
#include "engine/align/survey_aligner.h"
#include "io/status.h"

namespace soffit {

Result<Alignment> AlignWithoutPoses(const AlignInput& input, const AlignOptions& options);

}  // namespace soffit
