#pragma once
// The JSON pointer of every number in a document, for the stress tests that put NaN, infinity and
// huge values into each numeric field of a scene file or a protocol message in turn.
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

}  // namespace lensroom::test
