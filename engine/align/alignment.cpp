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

}  // namespace soffit
