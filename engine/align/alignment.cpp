#include "engine/align/alignment.h"

namespace soffit {

const char* PairKindName(PairKind kind) {
  switch (kind) {
    case PairKind::kAlong: return "along";
    case PairKind::kRig: return "rig";
    case PairKind::kCross: return "cross";
  }
  return "along";
}

bool PairKindFromName(const std::string& name, PairKind* kind) {
  for (PairKind k : {PairKind::kAlong, PairKind::kRig, PairKind::kCross}) {
    if (name == PairKindName(k)) {
      *kind = k;
      return true;
    }
  }
  return false;
}

const AlignedLens* LensOf(const Alignment& alignment, int camera) {
  for (const AlignedLens& lens : alignment.lenses) {
    if (lens.camera == camera) return &lens;
  }
  return nullptr;
}

Camera WithLens(Camera camera, const AlignedLens& lens) {
  camera.fx = camera.fy = lens.focal_px;
  camera.cx = lens.cx;
  camera.cy = lens.cy;
  camera.k1 = lens.k1;
  camera.k2 = lens.k2;
  camera.p1 = camera.p2 = 0;
  return camera;
}

Camera AlignedCamera(const Alignment& alignment, const std::vector<Camera>& survey_cameras,
                     int camera) {
  const Camera& c = survey_cameras.at(static_cast<size_t>(camera));
  const AlignedLens* lens = LensOf(alignment, camera);
  return lens != nullptr ? WithLens(c, *lens) : c;
}

std::vector<Camera> AlignedCameras(const Alignment& alignment,
                                   const std::vector<Camera>& survey_cameras) {
  std::vector<Camera> out;
  out.reserve(survey_cameras.size());
  for (size_t c = 0; c < survey_cameras.size(); ++c) {
    out.push_back(AlignedCamera(alignment, survey_cameras, static_cast<int>(c)));
  }
  return out;
}

}  // namespace soffit
