#pragma once
// The JSON pointer of every number in a document, for the stress tests that put NaN, infinity and
// huge values into each numeric field of a scene file or a protocol message in turn; and a
// comparison of documents with numbers within a tolerance.
#include <nlohmann/json.hpp>

#include <vector>

namespace lensroom::test {

inline void collectNumbers(const nlohmann::json& j, const nlohmann::json::json_pointer& at,
                           std::vector<nlohmann::json::json_pointer>& out) {
  if (j.is_number()) {
    out.push_back(at);
  } else if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) collectNumbers(it.value(), at / it.key(), out);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) collectNumbers(j[i], at / i, out);
  }
}

inline std::vector<nlohmann::json::json_pointer> numericFields(const nlohmann::json& doc) {
  std::vector<nlohmann::json::json_pointer> out;
  collectNumbers(doc, nlohmann::json::json_pointer(), out);
  return out;
}

// Equal documents, numbers within `tolerance` of each other (a quaternion the parser normalises
// again may move in its last bits).
inline bool nearlyEqual(const nlohmann::json& a, const nlohmann::json& b,
                        double tolerance = 1e-12) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    return x == y || (x - y <= tolerance && y - x <= tolerance);
  }
  if (a.type() != b.type() || a.size() != b.size()) return false;
  if (a.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (!b.contains(it.key()) || !nearlyEqual(it.value(), b[it.key()], tolerance)) return false;
    }
    return true;
  }
  if (a.is_array()) {
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!nearlyEqual(a[i], b[i], tolerance)) return false;
    }
    return true;
  }
  return a == b;
}

}  // namespace lensroom::test
