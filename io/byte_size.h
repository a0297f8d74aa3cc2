// Memory and disk sizes as users write them: "512MiB", "1GiB", "1.5G", "800M", "4096" (bytes).
// K/M/G/T and KiB/MiB/GiB/TiB are all powers of 1024 (a budget is about RAM, which is counted in
// binary units); "KB"/"MB"/"GB" are accepted as the same. Case does not matter.
#pragma once

#include <cstdint>
#include <string>

#include "io/status.h"

namespace soffit {

// `option` names the flag in the error, e.g. "--memory".
Result<int64_t> ParseByteSize(const std::string& text, const std::string& option);

}  // namespace soffit
