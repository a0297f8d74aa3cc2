// Status and Result: how io/ and tiles/ report per-file and per-tile failures as values.
//
// Contract: a Status is a cheap value (an enum and a message); `ok()` must be looked at by the
// caller ([[nodiscard]]). Messages are single lines of the form "FILE: FIELD: what is wrong"
// so the CLI can print them unchanged. Thread safety: plain values, no shared state.
#pragma once

#include <exception>
#include <optional>
#include <string>
#include <utility>

namespace soffit {

enum class StatusCode {
  kOk = 0,
  kInvalidInput,  // the user's data is wrong: a field, a file, a size (CLI exit code 2)
  kNotFound,      // a named file or key does not exist (also bad input: exit code 2)
  kIoError,       // the system failed us: disk full, permission, short write (exit code 1)
  kInternal,      // a bug or a broken invariant (exit code 1)
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }
  static Status Invalid(std::string m) { return {StatusCode::kInvalidInput, std::move(m)}; }
  static Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
  static Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // True when the failure is the user's input rather than the system or the code.
  bool is_input_error() const {
    return code_ == StatusCode::kInvalidInput || code_ == StatusCode::kNotFound;
  }

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

// A value or the Status explaining why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design, like expected
  Result(Status status) : status_(std::move(status)) {}  // NOLINT

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() & { return *value_; }
  const T& operator*() const& { return *value_; }

 private:
  Status status_;
  std::optional<T> value_;
};

// Thrown (by engine/ CHECKs and by the CLI layer) to carry a Status through TBB and up to main,
// which prints `what()` as the one error line and exits 2 for input errors, 1 otherwise.
class StatusError : public std::exception {
 public:
  explicit StatusError(Status status) : status_(std::move(status)) {}
  const char* what() const noexcept override { return status_.message().c_str(); }
  const Status& status() const { return status_; }

 private:
  Status status_;
};

// Returns the status from the enclosing function when it is not ok.
#define SOFFIT_RETURN_IF_ERROR(expr)            \
  do {                                          \
    ::soffit::Status soffit_status_ = (expr);   \
    if (!soffit_status_.ok()) return soffit_status_; \
  } while (0)

}  // namespace soffit
