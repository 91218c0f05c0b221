#include "client/study_text.h"

#include <cctype>
#include <vector>

namespace lensroom::client {
namespace {

using nlohmann::json;

// The member `key` of an object, or null (GCC 12 warns about json::find's iterators).
const json& member(const json& j, const char* key) {
  static const json none;
  return j.is_object() && j.contains(key) ? j.at(key) : none;
}

std::string text(const json& j, const char* key) {
  const json& v = member(j, key);
  return v.is_string() ? v.get<std::string>() : "";
}

}  // namespace

std::string dicomPersonName(const std::string& pn) {
  if (pn.find('^') == std::string::npos) return pn;
  std::vector<std::string> parts(1);
  for (char c : pn) {
    if (c == '^') {
      parts.emplace_back();
    } else {
      parts.back() += c;
    }
  }
  std::string rest;
  for (std::size_t i = 1; i < parts.size(); ++i) {
    if (!parts[i].empty()) rest += (rest.empty() ? "" : " ") + parts[i];
  }
  if (parts[0].empty()) return rest;
  return rest.empty() ? parts[0] : parts[0] + ", " + rest;
}

std::string dicomDate(const std::string& da) {
  if (da.size() != 8) return da;
  for (char c : da) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return da;
  }
  return da.substr(0, 4) + "-" + da.substr(4, 2) + "-" + da.substr(6, 2);
}

std::string patientLine(const json& welcome) {
  const json& study = member(welcome, "study");
  if (!study.is_object()) return "";
  std::string line;
  auto add = [&line](const std::string& s) {
    if (!s.empty()) line += (line.empty() ? "" : "  ") + s;
  };
  if (const json& p = member(study, "patient"); p.is_object()) {
    const std::string name = dicomPersonName(text(p, "name")), id = text(p, "id");
    std::string who = name;
    if (!id.empty()) who += (who.empty() ? "(" : " (") + id + ")";
    if (!who.empty()) add("patient " + who);
    add(dicomDate(text(p, "study_date")));
    add(text(p, "study_description"));
  }
  std::string series;
  if (const json& s = member(study, "series"); s.is_array()) {
    for (const auto& e : s) {
      const std::string d = text(e, "series_description");
      if (!d.empty()) series += (series.empty() ? "" : ", ") + d;
    }
  }
  if (!series.empty()) add("series: " + series);
  return line;
}

std::string labelLine(const json& state, const std::string& userId) {
  const json& users = member(state, "users");
  if (!users.is_array()) return "";
  for (const auto& u : users) {
    if (text(u, "id") != userId) continue;
    const json& label = member(u, "label");
    const json& id = member(label, "id");
    if (!id.is_number_integer()) return "";
    const long long n = id.get<long long>();
    if (n == 0) return "no label here";
    const std::string name = text(label, "name");
    return "label " + std::to_string(n) + (name.empty() ? "" : ": " + name);
  }
  return "";
}

}  // namespace lensroom::client
