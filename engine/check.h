// SOFFIT_CHECK: how engine/ states its invariants.
//
// A failed check throws soffit::StatusError with a kInternal status naming the condition and
// the source line; TBB carries the exception out of parallel loops to the caller, and the CLI
// prints it as one line with exit code 1. Library code never calls exit() or abort().
// SOFFIT_CHECK_INPUT is the same for conditions on the user's data (exit code 2).
#pragma once

#include <sstream>
#include <string>

#include "io/status.h"

namespace soffit::internal {

[[noreturn]] void CheckFailed(const char* file, int line, const char* condition,
                              const std::string& message, bool input_error);

}  // namespace soffit::internal

#define SOFFIT_CHECK(cond, message)                                                    \
  do {                                                                                 \
    if (!(cond)) {                                                                     \
      std::ostringstream soffit_check_ss_;                                             \
      soffit_check_ss_ << message;                                                     \
      ::soffit::internal::CheckFailed(__FILE__, __LINE__, #cond, soffit_check_ss_.str(), \
                                      false);                                          \
    }                                                                                  \
  } while (0)

#define SOFFIT_CHECK_INPUT(cond, message)                                              \
  do {                                                                                 \
    if (!(cond)) {                                                                     \
      std::ostringstream soffit_check_ss_;                                             \
      soffit_check_ss_ << message;                                                     \
      ::soffit::internal::CheckFailed(__FILE__, __LINE__, #cond, soffit_check_ss_.str(), \
                                      true);                                           \
    }                                                                                  \
  } while (0)
