// Alignment without poses (the folder form): one canvas_from_image homography per image.
//
// The images are first placed by chaining pairwise homographies along a maximum spanning tree
// of the match graph (most inliers first), from the reference image (the first image of the
// reference strip, whose translation fixes the gauge). Then, when the global
// level is selected, one sparse least-squares problem refines every homography against every
// admitted match, with the crack-detection paper's distortion term (its Eqs. 4-6) keeping
// each homography near a rigid, unit-scale rectangle so the chain cannot fan out, and a
// stiffer shape term (no shear, equal axis scales, no perspective) that leaves each frame's
// own scale and rotation to the matches. That term on
// every image, not one fixed reference frame, sets the canvas's rotation, scale and
// perspective, so no single frame's tilt is imposed on the whole canvas.
// The canvas is in the reference image's pixels; its plane is nominal (the survey's GSD only
// names a pixel size), so the result is true up to a similarity.
// Thread safety: reentrant.
#pragma once

#include "engine/align/align_options.h"
#include "engine/align/alignment.h"
#include "engine/align/survey_aligner.h"
#include "io/status.h"

namespace soffit {

Result<Alignment> AlignWithoutPoses(const AlignInput& input, const AlignOptions& options);

}  // namespace soffit
