#include "protocol/json_reader.h"

#include <cmath>

namespace lensroom {

namespace {
const char* typeName(const nlohmann::json& v) {
  return v.type_name();
}
// A key or string from the document, cut short for an error message (a client may send a name
// of 60,000 characters; its error quotes a prefix only).
std::string clip(const std::string& s) {
  constexpr std::size_t kMax = 40;
  if (s.size() <= kMax) return s;
  std::size_t n = kMax;
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0u) == 0x80u) --n;
  return s.substr(0, n) + "...";
}
std::string shortValue(const nlohmann::json& v) {
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}
}  // namespace

JsonPathError::JsonPathError(std::string pointer, const std::string& message)
    : std::runtime_error((pointer.empty() ? std::string("/") : pointer) + ": " + message),
      pointer_(std::move(pointer)) {}

std::string jsonPointerEscape(const std::string& token) {
  std::string out;
  for (char c : token) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

JsonReader::JsonReader(const nlohmann::json& value, std::string pointer)
    : value_(&value), pointer_(std::move(pointer)) {}

void JsonReader::fail(const std::string& message) const {
  throw JsonPathError(pointer_, message);
}

void JsonReader::requireObject() const {
  if (!value_->is_object()) fail(std::string("expected an object, got ") + typeName(*value_));
}

bool JsonReader::has(const std::string& key) const {
  return value_->is_object() && value_->contains(key);
}

JsonReader JsonReader::at(const std::string& key) const {
  requireObject();
  auto it = value_->find(key);
  if (it == value_->end()) fail("missing member \"" + key + "\"");
  return JsonReader(*it, pointer_ + "/" + jsonPointerEscape(key));
}

std::optional<JsonReader> JsonReader::find(const std::string& key) const {
  requireObject();
  auto it = value_->find(key);
  if (it == value_->end()) return std::nullopt;
  return JsonReader(*it, pointer_ + "/" + jsonPointerEscape(key));
}

void JsonReader::allowOnly(std::initializer_list<const char*> keys) const {
  requireObject();
  for (auto it = value_->begin(); it != value_->end(); ++it) {
    bool known = false;
    for (const char* k : keys) known = known || it.key() == k;
    if (!known) {
      JsonReader(*it, pointer_ + "/" + jsonPointerEscape(clip(it.key()))).fail("unknown member");
    }
  }
}

std::vector<std::string> JsonReader::keys() const {
  requireObject();
  std::vector<std::string> out;
  for (auto it = value_->begin(); it != value_->end(); ++it) out.push_back(it.key());
  return out;
}

std::vector<JsonReader> JsonReader::array(std::size_t minSize, std::size_t maxSize) const {
  if (!value_->is_array()) fail(std::string("expected an array, got ") + typeName(*value_));
  const std::size_t n = value_->size();
  if (n < minSize || n > maxSize) {
    if (minSize == maxSize) {
      fail("expected " + std::to_string(minSize) + " elements, got " + std::to_string(n));
    }
    fail("expected " + std::to_string(minSize) + " to " +
         (maxSize == std::numeric_limits<std::size_t>::max() ? std::string("any number of")
                                                             : std::to_string(maxSize)) +
         " elements, got " + std::to_string(n));
  }
  std::vector<JsonReader> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    out.emplace_back((*value_)[i], pointer_ + "/" + std::to_string(i));
  }
  return out;
}

double JsonReader::number(double lo, double hi) const {
  if (!value_->is_number()) fail(std::string("expected a number, got ") + typeName(*value_));
  const double v = value_->get<double>();
  if (!std::isfinite(v)) fail("number is not finite");
  if (v < lo || v > hi) {
    fail("number " + shortValue(*value_) + " out of range [" + nlohmann::json(lo).dump() + ", " +
         nlohmann::json(hi).dump() + "]");
  }
  return v;
}

std::int64_t JsonReader::integer(std::int64_t lo, std::int64_t hi) const {
  std::int64_t v = 0;
  if (value_->is_number_integer()) {
    if (value_->is_number_unsigned() &&
        value_->get<std::uint64_t>() >
            static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      fail("integer too large");
    }
    v = value_->get<std::int64_t>();
  } else if (value_->is_number_float()) {
    const double d = value_->get<double>();
    if (!std::isfinite(d) || d != std::floor(d) || std::fabs(d) > 9.007199254740992e15) {
      fail("expected an integer, got " + shortValue(*value_));
    }
    v = static_cast<std::int64_t>(d);
  } else {
    fail(std::string("expected an integer, got ") + typeName(*value_));
  }
  if (v < lo || v > hi) {
    fail("integer " + std::to_string(v) + " out of range [" + std::to_string(lo) + ", " +
         std::to_string(hi) + "]");
  }
  return v;
}

bool JsonReader::boolean() const {
  if (!value_->is_boolean()) fail(std::string("expected true or false, got ") + typeName(*value_));
  return value_->get<bool>();
}

std::string JsonReader::string() const {
  if (!value_->is_string()) fail(std::string("expected a string, got ") + typeName(*value_));
  return value_->get<std::string>();
}

glm::dvec3 JsonReader::vec3(double lo, double hi) const {
  auto a = array(3, 3);
  return {a[0].number(lo, hi), a[1].number(lo, hi), a[2].number(lo, hi)};
}

glm::dvec4 JsonReader::vec4(double lo, double hi) const {
  auto a = array(4, 4);
  return {a[0].number(lo, hi), a[1].number(lo, hi), a[2].number(lo, hi), a[3].number(lo, hi)};
}

glm::dquat JsonReader::quaternion(double tolerance) const {
  auto a = array(4, 4);
  const double w = a[0].number(), x = a[1].number(), y = a[2].number(), z = a[3].number();
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  if (!std::isfinite(n) || std::fabs(n - 1.0) > tolerance) {
    fail("quaternion [w, x, y, z] must have unit length (|q| = " + nlohmann::json(n).dump() +
         ", tolerance " + nlohmann::json(tolerance).dump() + ")");
  }
  return glm::dquat(w / n, x / n, y / n, z / n);
}

glm::dmat4 JsonReader::mat4RowMajor() const {
  auto rows = array(4, 4);
  glm::dmat4 m(1.0);
  for (int r = 0; r < 4; ++r) {
    auto cols = rows[static_cast<std::size_t>(r)].array(4, 4);
    for (int c = 0; c < 4; ++c) m[c][r] = cols[static_cast<std::size_t>(c)].number();
  }
  return m;
}

std::string JsonReader::oneOf(const std::vector<std::string>& names,
                              const std::string& what) const {
  if (!value_->is_string()) {
    fail("expected a " + what + " name (string), got " + std::string(typeName(*value_)));
  }
  const std::string s = value_->get<std::string>();
  for (const auto& n : names) {
    if (n == s) return s;
  }
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  fail("unknown " + what + " \"" + clip(s) + "\" (expected one of: " + list + ")");
}

nlohmann::json jsonVec3(const glm::dvec3& v) {
  return nlohmann::json::array({v.x, v.y, v.z});
}
nlohmann::json jsonVec4(const glm::dvec4& v) {
  return nlohmann::json::array({v.x, v.y, v.z, v.w});
}
nlohmann::json jsonQuaternion(const glm::dquat& q) {
  return nlohmann::json::array({q.w, q.x, q.y, q.z});
}
nlohmann::json jsonMat4RowMajor(const glm::dmat4& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m[0][r], m[1][r], m[2][r], m[3][r]});
  return rows;
}

}  // namespace lensroom
