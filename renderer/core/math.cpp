#include "renderer/core/math.h"

#include <algorithm>
#include <cmath>

namespace lensroom {

Interval intersect(const Interval& a, const Interval& b) {
  return {std::max(a.t0, b.t0), std::min(a.t1, b.t1)};
}

glm::dmat4 Pose::worldFromLocal() const {
  glm::dmat4 m = glm::mat4_cast(orientation);
  m[3] = glm::dvec4(position, 1.0);
  return m;
}

glm::dmat4 Pose::localFromWorld() const {
  const glm::dmat3 rt = glm::transpose(glm::mat3_cast(orientation));
  glm::dmat4 m(rt);
  m[3] = glm::dvec4(-(rt * position), 1.0);
  return m;
}

glm::dvec3 Pose::axis(int i) const {
  glm::dvec3 e(0.0);
  e[i] = 1.0;
  return orientation * e;
}

std::optional<glm::dquat> renormalisedQuaternion(const glm::dquat& q, std::string* why) {
  const double n2 = q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z;
  const double n = std::sqrt(n2);
  if (!std::isfinite(n)) {
    if (why != nullptr) *why = "quaternion has a non-finite component";
    return std::nullopt;
  }
  if (std::fabs(n - 1.0) > kQuaternionTolerance) {
    if (why != nullptr) *why = "quaternion is not unit length (|q| = " + std::to_string(n) + ")";
    return std::nullopt;
  }
  return glm::dquat(q.w / n, q.x / n, q.y / n, q.z / n);
}

glm::dquat quaternionFromAxisAngle(const glm::dvec3& axis, double radians) {
  const glm::dvec3 a = glm::normalize(axis);
  const double s = std::sin(radians * 0.5);
  return glm::dquat(std::cos(radians * 0.5), a.x * s, a.y * s, a.z * s);
}

glm::dquat quaternionLookAlong(const glm::dvec3& direction, const glm::dvec3& up) {
  // Columns: local x, y, z in world. z = direction; y as close to `up` as possible.
  const glm::dvec3 z = glm::normalize(direction);
  glm::dvec3 x = glm::cross(up, z);
  if (glm::length(x) < 1e-12)
    x = glm::cross(std::fabs(z.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0), z);
  x = glm::normalize(x);
  const glm::dvec3 y = glm::cross(z, x);
  glm::dquat q = glm::quat_cast(glm::dmat3(x, y, z));
  return glm::normalize(q);
}

bool isFinite(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

Ray transformRayAffine(const glm::dmat4& m, const Ray& r) {
  return {transformPoint(m, r.origin), transformVector(m, r.direction)};
}

Interval intersectAabb(const Ray& r, const glm::dvec3& lo, const glm::dvec3& hi) {
  Interval out = Interval::all();
  for (int a = 0; a < 3; ++a) {
    const double o = r.origin[a], d = r.direction[a];
    // A subnormal component's reciprocal overflows: then 0 * inf (origin on a face) is NaN and the
    // interval could come out empty. Such a ray moves < 1e-290 mm across the slab over any finite
    // t, so it is treated exactly as a parallel one.
    const double inv = 1.0 / d;
    if (d == 0.0 || !std::isfinite(inv)) {
      // Parallel to the slab: inside for all t (face planes included) or never.
      if (o < lo[a] || o > hi[a]) return {};
      continue;
    }
    double t0 = (lo[a] - o) * inv, t1 = (hi[a] - o) * inv;
    if (t0 > t1) std::swap(t0, t1);
    out.t0 = std::max(out.t0, t0);
    out.t1 = std::min(out.t1, t1);
  }
  return out;
}

}  // namespace lensroom
