#include "renderer/core/regions.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace lensroom {

const char* regionName(Region r) {
  switch (r) {
    case Region::Context:
      return "context";
    case Region::Trace:
      return "trace";
    case Region::Sculpt:
      return "sculpt";
    case Region::Focus:
      return "focus";
  }
  return "context";
}

bool parseRegion(const std::string& name, Region* out) {
  for (Region r : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
    if (name == regionName(r)) {
      *out = r;
      return true;
    }
  }
  return false;
}

const char* modeName(Mode m) {
  switch (m) {
    case Mode::Volume:
      return "volume";
    case Mode::Slice:
      return "slice";
    case Mode::Subvolume:
      return "subvolume";
    case Mode::Hidden:
      return "hidden";
  }
  return "volume";
}

bool parseMode(const std::string& name, Mode* out) {
  for (Mode m : {Mode::Volume, Mode::Slice, Mode::Subvolume, Mode::Hidden}) {
    if (name == modeName(m)) {
      *out = m;
      return true;
    }
  }
  return false;
}

double pointLineDistance(const glm::dvec3& p, const Ray& r) {
  const glm::dvec3 d = glm::normalize(r.direction);
  const glm::dvec3 v = p - r.origin;
  return glm::length(v - glm::dot(v, d) * d);
}

double traceWeight(const TraceBlend& b, const Ray& ray, const glm::dvec3& lensCentre) {
  double wDistance = 0.0;
  if (b.distanceWeight) {
    wDistance = std::clamp(pointLineDistance(lensCentre, ray) / b.distanceFalloffMm, 0.0, 1.0);
  }
  return std::clamp(b.wUser, 0.0, 1.0) * (1.0 - wDistance);
}

Region classifyPoint(const RegionGeometry& g, const glm::dvec3& p, int* shownLens) {
  if (shownLens != nullptr) *shownLens = -1;
  if (g.focus && containsPoint(*g.focus, p)) return Region::Focus;
  for (std::size_t i = 0; i < g.lenses.size(); ++i) {
    if (!containsPoint(g.lenses[i], p)) continue;
    if (shownLens != nullptr) *shownLens = static_cast<int>(i);
    return Region::Focus;
  }
  for (const auto& s : g.sculpt) {
    if (containsPoint(s, p)) return Region::Sculpt;
  }
  for (const auto& s : g.trace) {
    if (containsPoint(s, p)) return Region::Trace;
  }
  return Region::Context;
}

namespace {
struct Event {
  double t;
  int delta;  // +1 entry, -1 exit
  Region region;
  int shownLens;  // -1, or the shown lens (region Focus)
};
}  // namespace

std::vector<RegionSegment> segmentRay(const RegionGeometry& g, const Ray& r, double tMin,
                                      double tMax) {
  std::vector<RegionSegment> out;
  if (!(tMin < tMax)) return out;
  std::vector<Event> ev;
  auto add = [&](const Solid& s, Region region, int shownLens) {
    const Interval i = intersect(intersectSolid(s, r), Interval{tMin, tMax});
    if (i.empty() || !(i.t0 < i.t1)) return;  // a tangent touch has no length
    ev.push_back({i.t0, +1, region, shownLens});
    ev.push_back({i.t1, -1, region, shownLens});
  };
  if (g.focus) add(*g.focus, Region::Focus, -1);
  for (std::size_t k = 0; k < g.lenses.size(); ++k)
    add(g.lenses[k], Region::Focus, static_cast<int>(k));
  for (const auto& s : g.sculpt) add(s, Region::Sculpt, -1);
  for (const auto& s : g.trace) add(s, Region::Trace, -1);
  // Entries before exits at equal t: touching solids form one region without a gap.
  std::sort(ev.begin(), ev.end(), [](const Event& a, const Event& b) {
    if (a.t != b.t) return a.t < b.t;
    return a.delta > b.delta;
  });

  int count[4] = {0, 0, 0, 0};  // the own lens counts as Focus; shown lenses count in `shown`
  std::vector<int> shown(g.lenses.size(), 0);
  const float c = g.sculpt.empty() ? 0.0f : 1.0f / static_cast<float>(g.sculpt.size());
  float parity = 0.0f;
  auto current = [&]() -> std::pair<Region, int> {
    if (count[static_cast<int>(Region::Focus)] > 0) return {Region::Focus, -1};
    for (std::size_t k = 0; k < shown.size(); ++k) {
      if (shown[k] > 0) return {Region::Focus, static_cast<int>(k)};
    }
    const bool inSculpt = g.sculptMethod == SculptMethod::ParityFloat
                              ? parity > 0.0f
                              : count[static_cast<int>(Region::Sculpt)] > 0;
    if (inSculpt) return {Region::Sculpt, -1};
    if (count[static_cast<int>(Region::Trace)] > 0) return {Region::Trace, -1};
    return {Region::Context, -1};
  };
  auto emit = [&](double t0, double t1, std::pair<Region, int> which) {
    if (!(t0 < t1)) return;
    const auto [region, lens] = which;
    if (!out.empty() && out.back().region == region && out.back().shownLens == lens &&
        out.back().t1 == t0) {
      out.back().t1 = t1;
    } else {
      out.push_back({t0, t1, region, lens});
    }
  };
  double t = tMin;
  std::size_t i = 0;
  while (i < ev.size()) {
    const double te = ev[i].t;
    emit(t, te, current());
    // Apply every event at this t.
    while (i < ev.size() && ev[i].t == te) {
      if (ev[i].shownLens >= 0) {
        shown[static_cast<std::size_t>(ev[i].shownLens)] += ev[i].delta;
      } else {
        count[static_cast<int>(ev[i].region)] += ev[i].delta;
      }
      if (ev[i].region == Region::Sculpt) parity += ev[i].delta > 0 ? c : -c;
      ++i;
    }
    t = std::max(t, te);
  }
  emit(t, tMax, current());
  return out;
}

}  // namespace lensroom
