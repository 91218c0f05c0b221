#include "renderer/core/auto_scene.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace lensroom {
namespace {

using nlohmann::json;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Every sample an integer in 0..65535 with 2 to 32 distinct values: a mask or a small label map
// (an 8-bit MR or CT has far more; an atlas with more labels comes with a table).
bool looksLikeLabels(const Volume& v) {
  if (v.minValue < 0.0f || v.maxValue > 65535.0f) return false;
  std::vector<bool> seen(static_cast<std::size_t>(v.maxValue) + 1, false);
  std::size_t distinct = 0;
  for (float x : v.voxels) {
    if (!(x == std::floor(x))) return false;  // NaN too
    const auto i = static_cast<std::size_t>(x);
    if (!seen[i]) {
      seen[i] = true;
      if (++distinct > 32) return false;
    }
  }
  return distinct >= 2;
}

json vec(const glm::dvec3& v) {
  return json::array({v.x, v.y, v.z});
}

const char* roleName(AutoRole r) {
  switch (r) {
    case AutoRole::Context:
      return "context";
    case AutoRole::Focus:
      return "focus";
    case AutoRole::Labels:
      return "labels";
    case AutoRole::Extra:
      break;
  }
  return "dataset";
}

// The transfer function for a dataset in a role: CT by Hounsfield ranges (bone for the context,
// soft tissue for a focus), MR and PET over their percentile range, label maps by their table.
json transferFunction(const AutoDataset& d, const std::string& modality, std::string* what) {
  if (modality == "labels") {
    *what = d.hasLabelTable ? "labels (its colour table)" : "labels (generated colours)";
    return {{"preset", "labels"}, {"dataset", d.id}};
  }
  if (modality == "CT") {
    const std::string p = d.role == AutoRole::Context ? "ct-bone" : "ct-soft-tissue";
    *what = p + " (Hounsfield units)";
    return {{"preset", p}};
  }
  const glm::dvec2 r = percentileRange(*d.volume, 0.01, 0.995);
  std::string p = "mr-default";
  if (modality == "PT") {
    p = "pet-hot-iron";
  } else if (d.role != AutoRole::Context) {
    p = "mr-brain";
  }
  *what = fmt::format("{} over [{:.6g}, {:.6g}] (1st to 99.5th percentile above the background)", p,
                      r.x, r.y);
  return {{"preset", p}, {"range", json::array({r.x, r.y})}};
}

}  // namespace

std::string autoModality(const AutoDataset& d) {
  const std::string m = d.study.modality;
  if (m == "SEG" || m == "RTSTRUCT" || d.role == AutoRole::Labels) return "labels";
  if (m == "CT") return "CT";
  if (m == "PT" || m == "NM") return "PT";
  if (m == "MR") return "MR";
  if (d.format == "inv3") return "CT";  // InVesalius stores CT in Hounsfield units
  const Volume& v = *d.volume;
  if (v.minValue <= -500.0f && v.maxValue >= 300.0f) return "CT";
  const std::string name = lower(std::filesystem::path(d.path).filename().string());
  if (name.find("pet") != std::string::npos || name.find("spect") != std::string::npos) {
    return "PT";
  }
  if (d.role != AutoRole::Context && (d.hasLabelTable || looksLikeLabels(v))) return "labels";
  return "MR";
}

std::string autoDatasetId(const std::string& path, const std::vector<std::string>& taken) {
  std::string name = std::filesystem::path(path).filename().string();
  if (name.empty()) name = std::filesystem::path(path).parent_path().filename().string();
  if (const auto dot = name.find('.'); dot != std::string::npos && dot > 0) name.resize(dot);
  std::string id;
  for (char c : lower(name)) {
    id += (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-') ? c : '-';
  }
  if (id.empty()) id = "dataset";
  std::string unique = id;
  for (int n = 2; std::find(taken.begin(), taken.end(), unique) != taken.end(); ++n) {
    unique = id + "-" + std::to_string(n);
  }
  return unique;
}

glm::dvec2 percentileRange(const Volume& v, double lo, double hi) {
  const std::size_t n = v.voxels.size();
  const std::size_t stride = std::max<std::size_t>(1, n / 2000000);
  std::vector<float> s;
  s.reserve(n / stride + 1);
  for (std::size_t i = 0; i < n; i += stride) {
    const float x = v.voxels[i];
    if (x > v.minValue && std::isfinite(x)) s.push_back(x);
  }
  if (s.empty()) return {v.minValue, static_cast<double>(v.minValue) + 1.0};
  auto at = [&](double f) {
    const auto k = static_cast<std::size_t>(std::clamp(f, 0.0, 1.0) * double(s.size() - 1));
    std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(k), s.end());
    return static_cast<double>(s[k]);
  };
  const double a = at(lo), b = at(hi);
  return b > a ? glm::dvec2(a, b) : glm::dvec2(a, a + 1.0);
}

AutoScene autoSceneDocument(const std::vector<AutoDataset>& datasets) {
  const AutoDataset* context = nullptr;
  const AutoDataset* focus = nullptr;
  const AutoDataset* labels = nullptr;
  for (const auto& d : datasets) {
    if (!d.volume) throw std::invalid_argument("dataset " + d.id + " has no volume");
    const AutoDataset** slot = d.role == AutoRole::Context  ? &context
                               : d.role == AutoRole::Focus  ? &focus
                               : d.role == AutoRole::Labels ? &labels
                                                            : nullptr;
    if (!slot) continue;
    if (*slot) throw std::invalid_argument(std::string("more than one ") + roleName(d.role));
    *slot = &d;
  }
  if (!context) throw std::invalid_argument("no context dataset (the first PATH)");

  AutoScene out;
  json doc = {{"format", "lensroom-scene"}, {"version", 1}};
  json list = json::array(), tfs = json::object();
  glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi(-lo);
  std::string description;
  for (const auto& d : datasets) {
    json e = {{"id", d.id}, {"path", d.path}};
    if (!d.registration.empty()) e["registration"] = d.registration;
    list.push_back(std::move(e));
    const std::string modality = autoModality(d);
    std::string what;
    tfs[d.id] = transferFunction(d, modality, &what);
    out.notes.push_back(fmt::format("{} {}: {} ({}), transfer function {}", roleName(d.role), d.id,
                                    d.path, modality, what));
    // The world box after the registration: its eight corners.
    const WorldBounds b = worldBounds(*d.volume);
    for (int c = 0; c < 8; ++c) {
      const glm::dvec4 p((c & 1) ? b.hi.x : b.lo.x, (c & 2) ? b.hi.y : b.lo.y,
                         (c & 4) ? b.hi.z : b.lo.z, 1.0);
      const glm::dvec3 w(d.registrationMatrix * p);
      lo = glm::min(lo, w);
      hi = glm::max(hi, w);
    }
    if (d.role != AutoRole::Extra) {
      description += (description.empty() ? "" : ", ") + std::string(roleName(d.role)) + " " +
                     std::filesystem::path(d.path).filename().string() + " (" + modality + ")";
    }
  }
  doc["description"] = "Built from the data: " + description;
  doc["datasets"] = std::move(list);
  doc["transfer_functions"] = std::move(tfs);

  // The camera looks at the union's centre from the front, right and above (RAS: +x right,
  // +y anterior, +z superior), far enough that the union's bounding sphere fits the 30 degree
  // view: every corner is on screen whatever the direction.
  const double fov = 30.0;
  const glm::dvec3 centre = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  const double radius = std::max(glm::length(half), 1.0);
  const glm::dvec3 dir = glm::normalize(glm::dvec3(0.47, 0.85, 0.25));
  const double distance = 1.02 * radius / std::sin(glm::radians(0.5 * fov));
  doc["camera"] = {{"projection", "perspective"},
                   {"eye", vec(centre + distance * dir)},
                   {"target", vec(centre)},
                   {"up", vec({0.0, 0.0, 1.0})},
                   {"fov_y_deg", fov}};
  doc["viewport"] = {{"width", 256}, {"height", 256}};

  // Focus + context: the focus dataset inside the lens, else the label map, else the context
  // itself with the focus's transfer function of its modality.
  const AutoDataset* inside = focus ? focus : labels;
  json preset = {{"name", "focus-context"}, {"context", context->id}, {"context_tf", context->id}};
  if (inside) {
    preset["focus"] = inside->id;
    preset["focus_tf"] = inside->id;
  } else {
    AutoDataset same = *context;
    same.role = AutoRole::Focus;
    std::string what;
    doc["transfer_functions"][context->id + "-focus"] =
        transferFunction(same, autoModality(*context), &what);
    preset["focus"] = context->id;
    preset["focus_tf"] = context->id + "-focus";
    out.notes.push_back("focus: " + context->id + " itself, transfer function " + what);
  }
  doc["preset"] = std::move(preset);
  if (!inside || autoModality(*inside) != "labels") {
    doc["regions"] = {{"focus", {{"shading", true}}}};
  }
  out.document = std::move(doc);
  return out;
}

}  // namespace lensroom
