#pragma once
// Typed, validating access to a JSON document with errors that name the JSON pointer of the bad
// value: "/regions/focus/mode: unknown mode \"volum\"". Used by scene files (renderer/core) and
// by the protocol's messages, which carry the same structures.
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

namespace lensroom {

// What JsonReader throws: what() is "<pointer>: <message>" ("" pointer shown as "/").
class JsonPathError : public std::runtime_error {
 public:
  JsonPathError(std::string pointer, const std::string& message);
  const std::string& pointer() const { return pointer_; }

 private:
  std::string pointer_;
};

// JSON pointer escaping of one reference token (RFC 6901: ~ -> ~0, / -> ~1).
std::string jsonPointerEscape(const std::string& token);

class JsonReader {
 public:
  JsonReader(const nlohmann::json& value, std::string pointer = "");

  const nlohmann::json& raw() const { return *value_; }
  const std::string& pointer() const { return pointer_; }
  [[noreturn]] void fail(const std::string& message) const;

  // Objects. at(): a required member; find(): an optional one. requireObject() checks the type;
  // allowOnly() refuses members not in the list ("/lens/sise: unknown member").
  bool isObject() const { return value_->is_object(); }
  void requireObject() const;
  bool has(const std::string& key) const;
  JsonReader at(const std::string& key) const;
  std::optional<JsonReader> find(const std::string& key) const;
  void allowOnly(std::initializer_list<const char*> keys) const;
  std::vector<std::string> keys() const;

  // Arrays (element pointers /path/0, /path/1 ...).
  std::vector<JsonReader> array(
      std::size_t minSize = 0, std::size_t maxSize = std::numeric_limits<std::size_t>::max()) const;

  // Scalars. Numbers must be finite (JSON has no NaN, but a parser extension or a huge literal
  // can produce inf) and within [lo, hi].
  double number(double lo = -std::numeric_limits<double>::max(),
                double hi = std::numeric_limits<double>::max()) const;
  std::int64_t integer(std::int64_t lo = std::numeric_limits<std::int64_t>::min(),
                       std::int64_t hi = std::numeric_limits<std::int64_t>::max()) const;
  bool boolean() const;
  std::string string() const;

  // Fixed-size vectors ([x, y, z]) and quaternions ([w, x, y, z], renormalised when within
  // kQuaternionTolerance of unit length, refused beyond it).
  glm::dvec3 vec3(double lo = -std::numeric_limits<double>::max(),
                  double hi = std::numeric_limits<double>::max()) const;
  glm::dvec4 vec4(double lo = -std::numeric_limits<double>::max(),
                  double hi = std::numeric_limits<double>::max()) const;
  glm::dquat quaternion(double tolerance = 1e-3) const;
  glm::dmat4 mat4RowMajor() const;  // 4 rows of 4 numbers (row-major as people write them)

  // A string that must be one of `names`: "unknown <what> \"x\" (expected a, b, c)".
  std::string oneOf(const std::vector<std::string>& names, const std::string& what) const;

 private:
  const nlohmann::json* value_;
  std::string pointer_;
};

// Writers matching the readers.
nlohmann::json jsonVec3(const glm::dvec3& v);
nlohmann::json jsonVec4(const glm::dvec4& v);
nlohmann::json jsonQuaternion(const glm::dquat& q);
nlohmann::json jsonMat4RowMajor(const glm::dmat4& m);

}  // namespace lensroom
