#include "io/json_reader.h"

#include <cmath>

namespace soffit {

Result<nlohmann::json> ParseJsonText(const std::string& text, const std::string& name) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.what() is "[json.exception.parse_error.101] parse error at line 3, column 5: ..."
    std::string what = e.what();
    const auto pos = what.find("parse error");
    if (pos != std::string::npos) what = what.substr(pos);
    return Status::Invalid(name + ": not valid JSON: " + what);
  }
}

std::string JsonField::where() const { return path_.empty() ? file_ : file_ + ": " + path_; }

void JsonField::Fail(const std::string& message) const {
  throw StatusError(Status::Invalid(where() + ": " + message));
}

std::string JsonField::Describe() const {
  if (value_ == nullptr || value_->is_null()) return "null";
  std::string text = value_->dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  switch (value_->type()) {
    case nlohmann::json::value_t::string: return "the string " + text;
    case nlohmann::json::value_t::boolean: return "the boolean " + text;
    case nlohmann::json::value_t::object: return "an object";
    case nlohmann::json::value_t::array: return "an array";
    default: return "the number " + text;
  }
}

void JsonField::ExpectObject() const {
  if (value_ == nullptr || !value_->is_object()) Fail("expected an object, got " + Describe());
}

void JsonField::ExpectArray() const {
  if (value_ == nullptr || !value_->is_array()) Fail("expected an array, got " + Describe());
}

bool JsonField::has(const std::string& key) const {
  ExpectObject();
  auto it = value_->find(key);
  return it != value_->end() && !it->is_null();
}

JsonField JsonField::operator[](const std::string& key) const {
  ExpectObject();
  const std::string child_path = path_.empty() ? key : path_ + "." + key;
  auto it = value_->find(key);
  if (it == value_->end() || it->is_null()) {
    throw StatusError(Status::Invalid(file_ + ": " + child_path + ": missing required field"));
  }
  return JsonField(&*it, file_, child_path);
}

JsonField JsonField::operator[](size_t index) const {
  ExpectArray();
  const std::string child_path = path_ + "[" + std::to_string(index) + "]";
  if (index >= value_->size()) {
    throw StatusError(Status::Invalid(file_ + ": " + child_path + ": missing array element"));
  }
  return JsonField(&(*value_)[index], file_, child_path);
}

size_t JsonField::size() const {
  ExpectArray();
  return value_->size();
}

std::string JsonField::String() const {
  if (value_ == nullptr || !value_->is_string()) Fail("expected a string, got " + Describe());
  return value_->get<std::string>();
}

double JsonField::Number() const {
  // JSON has no NaN or infinity; nlohmann parses neither, but a program that writes them
  // produces `null` or strings like "NaN", which land here as wrong types.
  if (value_ != nullptr && value_->is_string()) {
    const std::string s = value_->get<std::string>();
    if (s == "NaN" || s == "nan" || s == "inf" || s == "-inf" || s == "Infinity" ||
        s == "-Infinity") {
      Fail("expected a finite number, got " + s);
    }
  }
  if (value_ == nullptr || !value_->is_number()) Fail("expected a number, got " + Describe());
  const double v = value_->get<double>();
  if (!std::isfinite(v)) Fail("expected a finite number, got " + Describe());
  return v;
}

int64_t JsonField::Integer() const {
  if (value_ == nullptr || !value_->is_number()) Fail("expected an integer, got " + Describe());
  if (!value_->is_number_integer()) {
    const double v = value_->get<double>();
    if (!std::isfinite(v) || v != std::floor(v)) {
      Fail("expected an integer, got " + Describe());
    }
    return static_cast<int64_t>(v);
  }
  return value_->get<int64_t>();
}

bool JsonField::Bool() const {
  if (value_ == nullptr || !value_->is_boolean()) Fail("expected true or false, got " + Describe());
  return value_->get<bool>();
}

Eigen::Vector3d JsonField::Vector3() const {
  ExpectArray();
  if (value_->size() != 3) {
    Fail("expected 3 numbers [x, y, z], got " + std::to_string(value_->size()));
  }
  return {(*this)[0].Number(), (*this)[1].Number(), (*this)[2].Number()};
}

Eigen::Vector2d JsonField::Vector2() const {
  ExpectArray();
  if (value_->size() != 2) Fail("expected 2 numbers, got " + std::to_string(value_->size()));
  return {(*this)[0].Number(), (*this)[1].Number()};
}

double JsonField::NumberOr(const std::string& key, double fallback) const {
  return has(key) ? (*this)[key].Number() : fallback;
}

int64_t JsonField::IntegerOr(const std::string& key, int64_t fallback) const {
  return has(key) ? (*this)[key].Integer() : fallback;
}

std::string JsonField::StringOr(const std::string& key, const std::string& fallback) const {
  return has(key) ? (*this)[key].String() : fallback;
}

}  // namespace soffit
