#include "client/hud.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>

#include <stb/stb_easy_font.h>

namespace lensroom::client {
namespace {

constexpr Rgba kText{1.0f, 1.0f, 1.0f, 1.0f};
constexpr Rgba kWarn{1.0f, 0.45f, 0.3f, 1.0f};
constexpr Rgba kPanel{0.0f, 0.0f, 0.0f, 0.55f};

float clamp01(float v) {
  return std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
}

void vertex(std::vector<HudVertex>& out, float x, float y, Rgba c) {
  out.push_back({x, y, c.r, c.g, c.b, c.a});
}

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

}  // namespace

PieArcs pieArcs(float lensStart, float lensEnd, float subvolumeStart, float subvolumeEnd) {
  PieArcs a;
  a.lensFrom = clamp01(std::min(lensStart, lensEnd));
  a.lensTo = clamp01(std::max(lensStart, lensEnd));
  // The sub-volume's fractions are of the lens depth; the unclamped lens extent places them (a
  // lens sticking out of the context still shows where inside the context the slab lies).
  const float s0 = clamp01(std::min(subvolumeStart, subvolumeEnd));
  const float s1 = clamp01(std::max(subvolumeStart, subvolumeEnd));
  const float len = lensEnd - lensStart;
  float f = lensStart + len * s0, t = lensStart + len * s1;
  if (f > t) std::swap(f, t);
  a.subFrom = std::clamp(clamp01(f), a.lensFrom, a.lensTo);
  a.subTo = std::clamp(clamp01(t), a.lensFrom, a.lensTo);
  return a;
}

void appendSector(std::vector<HudVertex>& out, float cx, float cy, float radius, float from,
                  float to, Rgba c) {
  if (!(to > from)) return;
  const int segments = std::max(1, static_cast<int>(std::ceil((to - from) * 64.0f)));
  const double twoPi = 2.0 * std::numbers::pi;
  auto at = [&](double turn, float& x, float& y) {
    x = cx + radius * static_cast<float>(std::sin(twoPi * turn));
    y = cy - radius * static_cast<float>(std::cos(twoPi * turn));
  };
  for (int i = 0; i < segments; ++i) {
    const double t0 = from + (to - from) * i / segments,
                 t1 = from + (to - from) * (i + 1) / segments;
    float x0, y0, x1, y1;
    at(t0, x0, y0);
    at(t1, x1, y1);
    vertex(out, cx, cy, c);
    vertex(out, x0, y0, c);
    vertex(out, x1, y1, c);
  }
}

void appendRect(std::vector<HudVertex>& out, float x, float y, float w, float h, Rgba c) {
  vertex(out, x, y, c);
  vertex(out, x + w, y, c);
  vertex(out, x + w, y + h, c);
  vertex(out, x, y, c);
  vertex(out, x + w, y + h, c);
  vertex(out, x, y + h, c);
}

float appendText(std::vector<HudVertex>& out, float x, float y, const std::string& text, Rgba c,
                 float scale) {
  // stb_easy_font: 4 vertices of 16 bytes (x, y, z floats, RGBA bytes) per quad.
  static thread_local std::vector<char> buffer;
  buffer.resize(std::max<std::size_t>(text.size() * 270 * 4, 1024));
  std::string copy = text;
  const int quads = stb_easy_font_print(0, 0, copy.data(), nullptr, buffer.data(),
                                        static_cast<int>(buffer.size()));
  for (int q = 0; q < quads; ++q) {
    float v[4][2];
    for (int k = 0; k < 4; ++k) {
      float xy[2];
      std::memcpy(xy, buffer.data() + (q * 4 + k) * 16, sizeof(xy));
      v[k][0] = x + xy[0] * scale;
      v[k][1] = y + xy[1] * scale;
    }
    vertex(out, v[0][0], v[0][1], c);
    vertex(out, v[1][0], v[1][1], c);
    vertex(out, v[2][0], v[2][1], c);
    vertex(out, v[0][0], v[0][1], c);
    vertex(out, v[2][0], v[2][1], c);
    vertex(out, v[3][0], v[3][1], c);
  }
  return textWidth(text, scale);
}

float textWidth(const std::string& text, float scale) {
  std::string copy = text;
  return static_cast<float>(stb_easy_font_width(copy.data())) * scale;
}

float textHeight(const std::string& text, float scale) {
  std::string copy = text;
  return static_cast<float>(stb_easy_font_height(copy.data())) * scale;
}

PiePlacement piePlacement(int width, int height) {
  const float r = std::clamp(static_cast<float>(std::min(width, height)) * 0.08f, 12.0f, 48.0f);
  return {static_cast<float>(width) - r - 10.0f, static_cast<float>(height) - r - 10.0f, r};
}

std::vector<HudVertex> buildHud(const HudInfo& info, int width, int height) {
  std::vector<HudVertex> out;
  const float scale = width >= 480 ? 2.0f : 1.0f;
  const float line = 10.0f * scale;
  // Top left: who and what.
  std::vector<std::pair<std::string, Rgba>> lines;
  lines.push_back({info.name + " (" + info.role + ")  view " + info.view, kText});
  if (!info.patient.empty()) lines.push_back({info.patient, kText});
  if (!info.acting.empty()) lines.push_back({"acting on " + info.acting, kText});
  if (!info.label.empty()) lines.push_back({info.label, kText});
  for (const auto& c : info.control) lines.push_back({c, kText});
  std::string perf = fixed(info.fps, 1) + " fps";
  perf += info.latencyMs >= 0 ? "  latency " + fixed(info.latencyMs, 0) + " ms" : "  latency -";
  if (info.decodeFailures) perf += "  decode failures " + std::to_string(info.decodeFailures);
  lines.push_back({info.connection, info.connection == "connected" ? kText : kWarn});
  lines.push_back({perf, kText});
  if (!info.tracker.empty()) {
    lines.push_back({info.tracker, info.tracker.find("LOST") != std::string::npos ? kWarn : kText});
  }
  if (!info.notice.empty()) lines.push_back({info.notice, kText});
  if (!info.error.empty()) lines.push_back({"error: " + info.error, kWarn});
  float panelW = 0;
  for (const auto& [t, c] : lines) panelW = std::max(panelW, textWidth(t, scale));
  appendRect(out, 4, 4, panelW + 8, line * static_cast<float>(lines.size()) + 6, kPanel);
  float y = 8;
  for (const auto& [t, c] : lines) {
    appendText(out, 8, y, t, c, scale);
    y += line;
  }
  // Bottom right: the depth tool.
  if (info.depthValid) {
    const PiePlacement p = piePlacement(width, height);
    const PieArcs a = pieArcs(info.lensStart, info.lensEnd, info.subvolumeStart, info.subvolumeEnd);
    appendSector(out, p.cx, p.cy, p.radius, 0.0f, 1.0f, kPieContext);
    appendSector(out, p.cx, p.cy, p.radius, a.lensFrom, a.lensTo, kPieLens);
    appendSector(out, p.cx, p.cy, p.radius, a.subFrom, a.subTo, kPieSubvolume);
    const std::string depth = fixed(info.contextDepthMm, 0) + " mm";
    appendText(out, p.cx - textWidth(depth, scale) / 2, p.cy - p.radius - line, depth, kText,
               scale);
  }
  return out;
}

std::vector<HudVertex> buildKeyMap(const std::vector<std::string>& lines, int width, int height) {
  std::vector<HudVertex> out;
  const float scale = width >= 640 ? 2.0f : 1.0f;
  const float line = 10.0f * scale;
  float w = 0;
  for (const auto& l : lines) w = std::max(w, textWidth(l, scale));
  const float h = line * static_cast<float>(lines.size() + 1) + 12;
  const float x = std::max(0.0f, (static_cast<float>(width) - w) / 2 - 8);
  const float y = std::max(0.0f, (static_cast<float>(height) - h) / 2);
  appendRect(out, x, y, w + 16, h, {0.0f, 0.0f, 0.0f, 0.8f});
  appendText(out, x + 8, y + 6, "keys (f1 closes)", kPieSubvolume, scale);
  float ty = y + 6 + line;
  for (const auto& l : lines) {
    appendText(out, x + 8, ty, l, kText, scale);
    ty += line;
  }
  return out;
}

}  // namespace lensroom::client
