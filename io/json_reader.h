// Typed access to a parsed JSON document that knows where it is, so every rejection names the
// file and the field path, e.g. `survey.json: images[12].camera: expected a string, got 3`.
//
// A JsonField is a cheap view (a pointer into the document and its path); it must not outlive
// the nlohmann::json it points into. Errors are thrown as soffit::StatusError with an
// kInvalidInput status and caught at the io/ boundary, which returns them as values.
// Thread safety: views are read-only; share the document, not the views, across threads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "io/status.h"

namespace soffit {

// Parses `text`; a syntax error is one line naming the file and where it is, e.g.
// `survey.json: not valid JSON: parse error at line 3, column 5: ...`.
Result<nlohmann::json> ParseJsonText(const std::string& text, const std::string& name);

class JsonField {
 public:
  JsonField(const nlohmann::json* value, std::string file, std::string path)
      : value_(value), file_(std::move(file)), path_(std::move(path)) {}

  const std::string& path() const { return path_; }
  const nlohmann::json& json() const { return *value_; }
  bool is_null() const { return value_ == nullptr || value_->is_null(); }

  // Members of an object. Required members throw when absent; optional ones report has().
  bool has(const std::string& key) const;
  JsonField operator[](const std::string& key) const;  // required member
  JsonField operator[](size_t index) const;            // array element
  size_t size() const;                                 // array length (throws if not an array)
  void ExpectObject() const;
  void ExpectArray() const;

  std::string String() const;
  double Number() const;  // finite numbers only: NaN and inf are rejected
  int64_t Integer() const;
  bool Bool() const;
  Eigen::Vector3d Vector3() const;  // [x, y, z]
  Eigen::Vector2d Vector2() const;  // [a, b]

  double NumberOr(const std::string& key, double fallback) const;
  int64_t IntegerOr(const std::string& key, int64_t fallback) const;
  std::string StringOr(const std::string& key, const std::string& fallback) const;

  // Throws kInvalidInput "FILE: PATH: message".
  [[noreturn]] void Fail(const std::string& message) const;
  // The location prefix "FILE: PATH" used by Fail, for callers building their own message.
  std::string where() const;

 private:
  std::string Describe() const;  // "a string \"x\"", "the number 3", ...

  const nlohmann::json* value_;
  std::string file_;
  std::string path_;
};

}  // namespace soffit
