#include "renderer/core/transform_io.h"

#include <fmt/core.h>

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

namespace lensroom {

namespace {
// RAS <-> LPS: negate x and y (its own inverse).
const glm::dmat4 kFlipXY(glm::dvec4(-1, 0, 0, 0), glm::dvec4(0, -1, 0, 0), glm::dvec4(0, 0, 1, 0),
                         glm::dvec4(0, 0, 0, 1));

glm::dmat4 fromRowMajor(const std::vector<double>& v) {
  glm::dmat4 m(1.0);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[c][r] = v[static_cast<std::size_t>(r * 4 + c)];
  return m;
}

[[noreturn]] void bad(const std::string& source, const std::string& what) {
  throw TransformError(fmt::format("{}: {}", source, what));
}
}  // namespace

void checkAffine(const glm::dmat4& m, const std::string& source) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r]))
        bad(source, fmt::format("non-finite entry at row {} column {}", r, c));
  if (m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 || m[3][3] != 1.0)
    bad(source, "last row must be 0 0 0 1 (an affine transform)");
  const glm::dmat3 a(m);
  const double scale = glm::length(a[0]) * glm::length(a[1]) * glm::length(a[2]);
  if (!(scale > 0.0) || std::abs(glm::determinant(a)) <= 1e-9 * scale)
    bad(source, "singular transform (determinant is zero)");
}

glm::dmat4 parseTransformJson(const std::string& text, const std::string& source) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) bad(source, "not valid JSON");
  bool lps = false;
  if (j.is_object()) {
    if (j.contains("space")) {
      if (!j["space"].is_string()) bad(source, "\"space\" must be \"RAS\" or \"LPS\"");
      const std::string space = j["space"].get<std::string>();
      if (space == "LPS")
        lps = true;
      else if (space != "RAS")
        bad(source, "\"space\" must be \"RAS\" or \"LPS\", not " + space);
    }
    if (!j.contains("matrix")) bad(source, "JSON object without \"matrix\"");
    j = j["matrix"];
  }
  std::vector<double> v;
  if (j.is_array() && j.size() == 4 && j[0].is_array()) {
    for (const auto& row : j) {
      if (!row.is_array() || row.size() != 4) bad(source, "matrix rows must hold 4 numbers each");
      for (const auto& x : row) {
        if (!x.is_number()) bad(source, "matrix entries must be numbers");
        v.push_back(x.get<double>());
      }
    }
  } else if (j.is_array() && j.size() == 16) {
    for (const auto& x : j) {
      if (!x.is_number()) bad(source, "matrix entries must be numbers");
      v.push_back(x.get<double>());
    }
  } else {
    bad(source, "matrix must be 4 rows of 4 numbers or 16 numbers (row-major)");
  }
  glm::dmat4 m = fromRowMajor(v);
  checkAffine(m, source);
  if (lps) m = kFlipXY * m * kFlipXY;
  return m;
}

glm::dmat4 parseItkTransform(const std::string& text, const std::string& source) {
  std::istringstream in(text);
  std::string line, type;
  std::vector<double> params, fixed;
  bool sawHeader = false;
  int transforms = 0;
  auto numbers = [&](const std::string& rest, const char* what) {
    std::istringstream s(rest);
    std::vector<double> out;
    std::string tok;
    while (s >> tok) {
      // istream >> double rejects "nan"/"inf" on some libstdc++; strtod takes them (checked below).
      char* end = nullptr;
      const double x = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0')
        bad(source, fmt::format("{}: '{}' is not a number", what, tok));
      out.push_back(x);
    }
    return out;
  };
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("#Insight Transform File", 0) == 0) {
      sawHeader = true;
      continue;
    }
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(0, colon), rest = line.substr(colon + 1);
    if (key == "Transform") {
      ++transforms;
      std::istringstream s(rest);
      s >> type;
    } else if (key == "Parameters") {
      params = numbers(rest, "Parameters");
    } else if (key == "FixedParameters") {
      fixed = numbers(rest, "FixedParameters");
    }
  }
  if (!sawHeader) bad(source, "not an ITK transform file (no '#Insight Transform File' line)");
  if (transforms != 1)
    bad(source, fmt::format("holds {} transforms; exactly one affine is supported", transforms));
  const bool affine =
      type.rfind("AffineTransform_", 0) == 0 || type.rfind("MatrixOffsetTransformBase_", 0) == 0;
  if (!affine || type.size() < 4 || type.compare(type.size() - 4, 4, "_3_3") != 0)
    bad(source, "unsupported transform type '" + type + "' (AffineTransform_double_3_3 expected)");
  if (params.size() != 12)
    bad(source, fmt::format("Parameters holds {} numbers, 12 expected", params.size()));
  if (fixed.empty()) fixed = {0, 0, 0};
  if (fixed.size() != 3)
    bad(source, fmt::format("FixedParameters holds {} numbers, 3 expected", fixed.size()));
  // ITK: y = A (x - c) + c + t, in LPS, fixed -> moving.
  glm::dmat4 movingFromFixed(1.0);
  glm::dvec3 c(fixed[0], fixed[1], fixed[2]), t(params[9], params[10], params[11]);
  glm::dmat3 a;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) a[k][r] = params[static_cast<std::size_t>(r * 3 + k)];
  const glm::dvec3 offset = t + c - a * c;
  for (int k = 0; k < 3; ++k) movingFromFixed[k] = glm::dvec4(a[k], 0.0);
  movingFromFixed[3] = glm::dvec4(offset, 1.0);
  checkAffine(movingFromFixed, source);
  return glm::inverse(kFlipXY * movingFromFixed * kFlipXY);
}

glm::dmat4 loadTransform(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw TransformError(path.string() + ": cannot open transform file");
  std::ostringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str(), name = path.string();
  std::string ext = path.extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext == ".json") return parseTransformJson(text, name);
  if (ext == ".tfm" || ext == ".txt") return parseItkTransform(text, name);
  throw TransformError(name + ": unknown transform format (expected .json, .tfm or .txt)");
}

}  // namespace lensroom
