#include "client/outline.h"

#include <array>
#include <cmath>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

namespace lensroom::client {
namespace {

using nlohmann::json;

// Defensive readers of server JSON: a member of the wrong type reads as the default.
glm::dvec3 vec3Of(const json& j, const char* k, glm::dvec3 d) {
  if (!j.is_object() || !j.contains(k)) return d;
  const json& a = j.at(k);
  if (!a.is_array() || a.size() != 3) return d;
  for (const auto& e : a) {
    if (!e.is_number()) return d;
  }
  return {a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()};
}
double numOf(const json& j, const char* k, double d) {
  return j.is_object() && j.contains(k) && j.at(k).is_number() ? j.at(k).get<double>() : d;
}
std::string strOf(const json& j, const char* k) {
  return j.is_object() && j.contains(k) && j.at(k).is_string() ? j.at(k).get<std::string>() : "";
}
glm::dquat quatOf(const json& j, const char* k) {
  if (!j.is_object() || !j.contains(k)) return {1, 0, 0, 0};
  const json& a = j.at(k);
  if (!a.is_array() || a.size() != 4) return {1, 0, 0, 0};
  for (const auto& e : a) {
    if (!e.is_number()) return {1, 0, 0, 0};
  }
  const glm::dquat q(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>(),
                     a.at(3).get<double>());
  const double l = glm::length(q);
  return l > 0.5 ? q / l : glm::dquat(1, 0, 0, 0);
}

// Points of the solid's outline in its unit frame (local / (size / 2)), as pairs.
std::vector<glm::dvec3> unitOutline(const std::string& shape) {
  std::vector<glm::dvec3> s;
  constexpr int kSteps = 32;
  auto ellipse = [&](int a, int b, double fixedValue, int fixedAxis) {
    for (int i = 0; i < kSteps; ++i) {
      for (int k : {i, i + 1}) {
        const double t = 2.0 * M_PI * k / kSteps;
        glm::dvec3 p(0.0);
        p[a] = std::cos(t);
        p[b] = std::sin(t);
        if (fixedAxis >= 0) p[fixedAxis] = fixedValue;
        s.push_back(p);
      }
    }
  };
  if (shape == "sphere") {
    ellipse(0, 1, 0.0, -1);
    ellipse(1, 2, 0.0, -1);
    ellipse(2, 0, 0.0, -1);
  } else if (shape == "cylinder") {
    ellipse(0, 1, -1.0, 2);
    ellipse(0, 1, 1.0, 2);
    for (const glm::dvec2 r :
         {glm::dvec2(1, 0), glm::dvec2(-1, 0), glm::dvec2(0, 1), glm::dvec2(0, -1)}) {
      s.emplace_back(r.x, r.y, -1.0);
      s.emplace_back(r.x, r.y, 1.0);
    }
  } else {  // box
    for (int axis = 0; axis < 3; ++axis) {
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      for (double u : {-1.0, 1.0}) {
        for (double v : {-1.0, 1.0}) {
          glm::dvec3 p0(0.0), p1(0.0);
          p0[a] = p1[a] = u;
          p0[b] = p1[b] = v;
          p0[axis] = -1.0;
          p1[axis] = 1.0;
          s.push_back(p0);
          s.push_back(p1);
        }
      }
    }
  }
  return s;
}

constexpr double kNearMm = 1e-3;  // perspective: segments are cut this far in front of the eye

}  // namespace

ViewCamera ViewCamera::fromJson(const json& c) {
  ViewCamera v;
  v.orthographic = strOf(c, "projection") == "orthographic";
  v.eye = vec3Of(c, "eye", v.eye);
  v.target = vec3Of(c, "target", v.target);
  v.up = vec3Of(c, "up", v.up);
  v.fovYDeg = numOf(c, "fov_y_deg", v.fovYDeg);
  v.orthoHeightMm = numOf(c, "ortho_height_mm", v.orthoHeightMm);
  return v;
}

bool ViewCamera::project(const glm::dvec3& world, double aspect, const Rect& rect,
                         glm::dvec2* out) const {
  const glm::dvec3 p = glm::dvec3(glm::lookAtRH(eye, target, up) * glm::dvec4(world, 1.0));
  double u = 0.0, v = 0.0;
  if (orthographic) {
    const double hh = orthoHeightMm * 0.5;
    u = p.x / (hh * aspect);
    v = p.y / hh;
  } else {
    if (p.z > -kNearMm) return false;
    const double th = std::tan(glm::radians(fovYDeg) * 0.5);
    u = p.x / (-p.z * th * aspect);
    v = p.y / (-p.z * th);
  }
  *out = {rect.x + (u + 1.0) * 0.5 * rect.w, rect.y + (1.0 - v) * 0.5 * rect.h};
  return std::isfinite(out->x) && std::isfinite(out->y);
}

Rgba ownerColour(std::size_t i) {
  static constexpr std::array<Rgba, 6> kPalette = {{{1.0f, 0.55f, 0.1f, 1.0f},
                                                    {0.2f, 0.8f, 1.0f, 1.0f},
                                                    {0.95f, 0.3f, 0.8f, 1.0f},
                                                    {0.4f, 1.0f, 0.3f, 1.0f},
                                                    {1.0f, 0.95f, 0.2f, 1.0f},
                                                    {0.6f, 0.5f, 1.0f, 1.0f}}};
  return kPalette[i % kPalette.size()];
}

std::vector<LensOutline> lensOutlines(const json& state, double aspect, const Rect& rect) {
  std::vector<LensOutline> out;
  if (!state.is_object() || !state.contains("users") || !state.at("users").is_array() ||
      !state.contains("birdseye")) {
    return out;
  }
  const json& birdseye = state.at("birdseye");
  if (!birdseye.is_object() || !birdseye.contains("camera")) return out;
  const ViewCamera cam = ViewCamera::fromJson(birdseye.at("camera"));
  const json& users = state.at("users");
  for (std::size_t i = 0; i < users.size(); ++i) {
    const json& u = users.at(i);
    if (!u.is_object() || !u.contains("lens") || !u.at("lens").is_object()) continue;
    const json& lens = u.at("lens");
    if (lens.contains("enabled") && lens.at("enabled").is_boolean() &&
        !lens.at("enabled").get<bool>())
      continue;
    LensOutline o;
    o.owner = strOf(u, "id");
    o.colour = ownerColour(i);
    const std::string name = strOf(u, "name");
    o.label = name.empty() ? o.owner : name;
    const std::string controller = strOf(u, "controller");
    if (!controller.empty()) o.label += " <- " + controller;
    if (u.contains("locks") && u.at("locks").is_object()) {
      const json& l = u.at("locks");
      bool locked = l.contains("depth_only") && l.at("depth_only").is_boolean() &&
                    l.at("depth_only").get<bool>();
      for (const char* k : {"translation", "rotation"}) {
        if (!l.contains(k) || !l.at(k).is_array()) continue;
        for (const auto& b : l.at(k)) locked |= b.is_boolean() && b.get<bool>();
      }
      if (locked) o.label += " [locked]";
    }
    const glm::dvec3 position = vec3Of(lens, "position", glm::dvec3(0.0));
    const glm::dvec3 half = 0.5 * vec3Of(lens, "size", glm::dvec3(10.0));
    const glm::dmat3 rotation = glm::mat3_cast(quatOf(lens, "orientation"));
    auto world = [&](const glm::dvec3& unit) { return position + rotation * (unit * half); };
    o.visible = cam.project(position, aspect, rect, &o.anchor);
    const std::vector<glm::dvec3> unit = unitOutline(strOf(lens, "shape"));
    for (std::size_t k = 0; k + 1 < unit.size(); k += 2) {
      glm::dvec2 a, b;
      if (cam.project(world(unit[k]), aspect, rect, &a) &&
          cam.project(world(unit[k + 1]), aspect, rect, &b)) {
        o.segments.push_back(a);
        o.segments.push_back(b);
      }
    }
    out.push_back(std::move(o));
  }
  return out;
}

void appendOutlines(std::vector<HudVertex>& out, const std::vector<LensOutline>& outlines,
                    float width, float textScale) {
  for (const LensOutline& o : outlines) {
    const Rgba c = o.colour;
    for (std::size_t k = 0; k + 1 < o.segments.size(); k += 2) {
      const glm::vec2 a(o.segments[k]), b(o.segments[k + 1]);
      glm::vec2 d = b - a;
      const float len = glm::length(d);
      if (!(len > 0.0f)) continue;
      const glm::vec2 n = glm::vec2(-d.y, d.x) / len * (0.5f * width);
      const glm::vec2 q[4] = {a + n, a - n, b - n, b + n};
      for (int i : {0, 1, 2, 0, 2, 3}) out.push_back({q[i].x, q[i].y, c.r, c.g, c.b, c.a});
    }
    if (o.visible) {
      const float x = static_cast<float>(o.anchor.x) + 4.0f,
                  y = static_cast<float>(o.anchor.y) - 4.0f - textHeight(o.label, textScale);
      appendRect(out, x - 2.0f, y - 2.0f, textWidth(o.label, textScale) + 4.0f,
                 textHeight(o.label, textScale) + 4.0f, {0.0f, 0.0f, 0.0f, 0.6f});
      appendText(out, x, y, o.label, c, textScale);
    }
  }
}

}  // namespace lensroom::client
