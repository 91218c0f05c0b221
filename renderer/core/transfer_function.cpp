#include "renderer/core/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace lensroom {

namespace {
template <typename P, typename F>
auto piecewise(const std::vector<P>& pts, double v, F get) -> decltype(get(pts[0])) {
  if (v <= pts.front().value) return get(pts.front());
  if (v >= pts.back().value) return get(pts.back());
  // First point with value > v; the segment [i-1, i] contains v.
  auto it =
      std::upper_bound(pts.begin(), pts.end(), v, [](double x, const P& p) { return x < p.value; });
  const P& b = *it;
  const P& a = *(it - 1);
  const double span = b.value - a.value;
  const double f = span > 0.0 ? (v - a.value) / span : 1.0;
  return get(a) + (get(b) - get(a)) * f;
}

glm::dvec3 hsv(double h, double s, double v) {
  h = h - std::floor(h);
  const double i = std::floor(h * 6.0), f = h * 6.0 - i;
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  switch (static_cast<int>(i) % 6) {
    case 0:
      return {v, t, p};
    case 1:
      return {q, v, p};
    case 2:
      return {p, v, t};
    case 3:
      return {p, q, v};
    case 4:
      return {t, p, v};
    default:
      return {v, p, q};
  }
}
// The fixed labels preset's colour for an id: golden-ratio hues, so neighbouring ids differ.
glm::dvec3 fixedLabelColour(std::int64_t id) {
  return hsv(static_cast<double>(id) * 0.6180339887498949, 0.65, 0.95);
}
// Opacity of a label at full alpha, per Scene::opacityReferenceMm.
constexpr double kLabelOpacity = 0.5;
}  // namespace

glm::dvec4 TransferFunction::evaluate(double value) const {
  if (kind == Kind::Labels) {
    const auto id = static_cast<std::int64_t>(std::llround(value));
    auto it = labels.find(id);
    return it == labels.end() ? otherLabel : it->second;
  }
  const glm::dvec3 c = colour.empty()
                           ? glm::dvec3(1.0)
                           : piecewise(colour, value, [](const ColourPoint& p) { return p.rgb; });
  const double a = opacity.empty()
                       ? 0.0
                       : piecewise(opacity, value, [](const OpacityPoint& p) { return p.alpha; });
  return {c, a};
}

const std::vector<std::string>& transferFunctionPresetNames() {
  static const std::vector<std::string> names = {
      "ct-bone", "ct-soft-tissue", "ct-skin", "mr-default", "mr-brain", "labels", "pet-hot-iron"};
  return names;
}

TransferFunction transferFunctionPreset(const std::string& name, double lo, double hi) {
  TransferFunction tf;
  const double r = hi > lo ? hi - lo : 1.0;
  auto at = [&](double f) { return lo + f * r; };
  if (name == "ct-bone") {
    tf.colour = {{150, {0.75, 0.55, 0.4}}, {400, {0.95, 0.9, 0.8}}, {1500, {1, 1, 1}}};
    tf.opacity = {{150, 0.0}, {300, 0.15}, {700, 0.6}, {1500, 0.9}};
  } else if (name == "ct-soft-tissue") {
    tf.colour = {{-150, {0.6, 0.2, 0.15}}, {40, {0.85, 0.45, 0.35}}, {250, {1, 0.9, 0.8}}};
    tf.opacity = {{-150, 0.0}, {-50, 0.02}, {60, 0.08}, {250, 0.2}, {1500, 0.5}};
  } else if (name == "ct-skin") {
    tf.colour = {{-600, {0.9, 0.65, 0.5}}, {0, {0.95, 0.75, 0.6}}};
    tf.opacity = {{-600, 0.0}, {-350, 0.3}, {-200, 0.6}, {3000, 0.6}};
  } else if (name == "mr-default") {
    tf.colour = {{at(0.0), {0, 0, 0}}, {at(1.0), {1, 1, 1}}};
    tf.opacity = {{at(0.2), 0.0}, {at(1.0), 0.25}};
  } else if (name == "mr-brain") {
    tf.colour = {
        {at(0.2), {0.55, 0.25, 0.2}}, {at(0.6), {0.95, 0.7, 0.55}}, {at(1.0), {1, 0.95, 0.9}}};
    tf.opacity = {{at(0.15), 0.0}, {at(0.4), 0.05}, {at(1.0), 0.4}};
  } else if (name == "labels") {
    tf.kind = TransferFunction::Kind::Labels;
    tf.otherLabel = {0, 0, 0, 0};
    for (int id = 1; id <= 255; ++id) tf.labels[id] = {fixedLabelColour(id), kLabelOpacity};
  } else if (name == "pet-hot-iron") {
    tf.colour = {{at(0.0), {0, 0, 0}},
                 {at(0.35), {0.9, 0, 0}},
                 {at(0.7), {1, 0.85, 0}},
                 {at(1.0), {1, 1, 1}}};
    tf.opacity = {{at(0.1), 0.0}, {at(1.0), 0.5}};
  } else {
    std::string list;
    for (const auto& n : transferFunctionPresetNames()) list += (list.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown transfer function preset \"" + name +
                                "\" (expected one of: " + list + ")");
  }
  return tf;
}

TransferFunction labelTransferFunction(const LabelTable& table) {
  TransferFunction tf;
  tf.kind = TransferFunction::Kind::Labels;
  tf.otherLabel = {0, 0, 0, 0};
  for (const auto& [id, l] : table.labels) {
    if (id == 0) continue;
    if (!l.hasColour) {
      tf.labels[id] = {fixedLabelColour(id), kLabelOpacity};
      continue;
    }
    tf.labels[id] = {l.r / 255.0, l.g / 255.0, l.b / 255.0, kLabelOpacity * (l.a / 255.0)};
  }
  return tf;
}

double WindowLevel::grey(double value) const {
  return std::clamp((value - (level - 0.5 * window)) / window, 0.0, 1.0);
}

}  // namespace lensroom
