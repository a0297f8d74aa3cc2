#include "tiles/tile_key.h"

#include <ostream>

namespace soffit {

std::string TileKey::ToString() const {
  return "L" + std::to_string(layer) + "/z" + std::to_string(level) + "/(" + std::to_string(tx) +
         "," + std::to_string(ty) + ")";
}

std::ostream& operator<<(std::ostream& os, const TileKey& key) { return os << key.ToString(); }

}  // namespace soffit
