#include "renderer/core/lens.h"

#include <algorithm>
#include <cmath>

namespace lensroom {

const char* solidShapeName(SolidShape s) {
  switch (s) {
    case SolidShape::Box:
      return "box";
    case SolidShape::Cylinder:
      return "cylinder";
    case SolidShape::Sphere:
      return "sphere";
  }
  return "box";
}

bool parseSolidShape(const std::string& name, SolidShape* out) {
  for (SolidShape s : {SolidShape::Box, SolidShape::Cylinder, SolidShape::Sphere}) {
    if (name == solidShapeName(s)) {
      *out = s;
      return true;
    }
  }
  return false;
}

namespace {
// The ray in the solid's unit frame: local / (size / 2). Same parameter t.
Ray unitRay(const Solid& s, const Ray& r) {
  const Ray local = transformRayAffine(s.pose.localFromWorld(), r);
  const glm::dvec3 inv = 2.0 / s.size;
  return {local.origin * inv, local.direction * inv};
}

// Where |o + t d| <= 1 (the unit disc or ball; d of any non-zero length), solved about the point
// of the ray closest to the centre, t_c = -(o.d)/(d.d), p = o + t_c d: t = t_c +- sqrt((1 - |p|^2)
// / d.d). Not from the raw quadratic: its c = |o|^2 - 1 drops the 1 entirely once |o| > ~1e8 radii
// (a 1e-6 mm lens seen from 100 mm), and b^2 - 4ac cancels to nothing; |p|^2 keeps it.
template <typename V>
Interval unitBallInterval(const V& o, const V& d) {
  const double a = glm::dot(d, d);
  if (a <= 0.0) return glm::dot(o, o) <= 1.0 ? Interval::all() : Interval{};
  const double tc = -glm::dot(o, d) / a;
  const V p = o + tc * d;
  const double h2 = 1.0 - glm::dot(p, p);
  if (h2 < 0.0) return {};
  const double h = std::sqrt(h2 / a);
  return {tc - h, tc + h};
}

}  // namespace

Interval intersectSolid(const Solid& s, const Ray& r) {
  const Ray u = unitRay(s, r);
  switch (s.shape) {
    case SolidShape::Box:
      return intersectAabb(u, glm::dvec3(-1.0), glm::dvec3(1.0));
    case SolidShape::Sphere:
      return unitBallInterval(u.origin, u.direction);
    case SolidShape::Cylinder: {
      const glm::dvec2 o(u.origin.x, u.origin.y), d(u.direction.x, u.direction.y);
      const Interval radial = unitBallInterval(o, d);  // along the axis: all or nothing
      Interval axial = Interval::all();
      if (u.direction.z == 0.0) {
        if (u.origin.z < -1.0 || u.origin.z > 1.0) return {};
      } else {
        double t0 = (-1.0 - u.origin.z) / u.direction.z, t1 = (1.0 - u.origin.z) / u.direction.z;
        if (t0 > t1) std::swap(t0, t1);
        axial = {t0, t1};
      }
      return intersect(radial, axial);
    }
  }
  return {};
}

bool containsPoint(const Solid& s, const glm::dvec3& world) {
  const glm::dvec3 p = transformPoint(s.pose.localFromWorld(), world) * (2.0 / s.size);
  switch (s.shape) {
    case SolidShape::Box:
      return std::fabs(p.x) <= 1.0 && std::fabs(p.y) <= 1.0 && std::fabs(p.z) <= 1.0;
    case SolidShape::Sphere:
      return glm::dot(p, p) <= 1.0;
    case SolidShape::Cylinder:
      return p.x * p.x + p.y * p.y <= 1.0 && std::fabs(p.z) <= 1.0;
  }
  return false;
}

double halfExtentAlong(const Solid& s, const glm::dvec3& d) {
  const glm::dvec3 h = s.size * 0.5;
  const double dx = glm::dot(d, s.pose.axis(0)), dy = glm::dot(d, s.pose.axis(1)),
               dz = glm::dot(d, s.pose.axis(2));
  switch (s.shape) {
    case SolidShape::Box:
      return h.x * std::fabs(dx) + h.y * std::fabs(dy) + h.z * std::fabs(dz);
    case SolidShape::Sphere:
      return std::sqrt(h.x * h.x * dx * dx + h.y * h.y * dy * dy + h.z * h.z * dz * dz);
    case SolidShape::Cylinder:
      return std::sqrt(h.x * h.x * dx * dx + h.y * h.y * dy * dy) + h.z * std::fabs(dz);
  }
  return 0.0;
}

glm::dvec3 pointAtDepth(const Solid& s, double depthFraction) {
  const double z = (depthFraction - 0.5) * s.size.z;
  return s.pose.position + z * s.pose.axis(2);
}

bool DofLocks::any() const {
  for (int i = 0; i < 3; ++i) {
    if (translation[static_cast<std::size_t>(i)] || rotation[static_cast<std::size_t>(i)])
      return true;
  }
  return false;
}

Pose applyLocks(const Pose& current, const Pose& requested, const DofLocks& locks) {
  Pose out = requested;
  for (int i = 0; i < 3; ++i) {
    if (locks.translation[static_cast<std::size_t>(i)]) out.position[i] = current.position[i];
  }
  // Relative rotation in the current lens frame: delta = current^-1 * requested, split into swing
  // and twist about local axes. One locked axis: drop its twist (delta = swing * twist). Two
  // locked: keep only the twist about the free axis. Three: keep the current orientation exactly.
  // Removing twists one after another instead leaves a residual rotation (second order in the
  // angle) that a fully locked lens would show under a tracker, and that hours of small steps
  // accumulate.
  const glm::dquat delta = glm::inverse(current.orientation) * requested.orientation;
  auto twistAbout = [&](int i) {
    glm::dquat t(delta.w, 0.0, 0.0, 0.0);
    t[i] = delta[i];  // glm::dquat indexes x, y, z, w
    const double n = glm::length(t);
    // A 180-degree swing has no twist about the axis: the twist is the identity.
    return n < 1e-15 ? glm::dquat(1.0, 0.0, 0.0, 0.0) : t / n;
  };
  int lockedCount = 0, freeAxis = -1, lockedAxis = -1;
  for (int i = 0; i < 3; ++i) {
    if (locks.rotation[static_cast<std::size_t>(i)]) {
      ++lockedCount;
      lockedAxis = i;
    } else {
      freeAxis = i;
    }
  }
  glm::dquat kept = delta;
  if (lockedCount == 3) {
    out.orientation = current.orientation;
    return out;
  }
  if (lockedCount == 2) kept = twistAbout(freeAxis);
  if (lockedCount == 1) kept = delta * glm::inverse(twistAbout(lockedAxis));
  out.orientation = glm::normalize(current.orientation * kept);
  return out;
}

}  // namespace lensroom
