#pragma once
// Small double-precision geometry shared by the model, the reference renderer and (mirrored in
// GLSL) the GL raycaster: rays, intervals, poses and the quaternion rules.
//
// Conventions: world space is millimetres, RAS. A quaternion is glm::dquat (w, x, y, z); a Pose
// maps a solid's local frame to world: world = position + rotate(orientation, local).
#include <limits>
#include <optional>
#include <string>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace lensroom {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A ray origin + t * direction; direction has unit length, so t is in world millimetres.
struct Ray {
  glm::dvec3 origin{0.0};
  glm::dvec3 direction{0.0, 0.0, -1.0};
  glm::dvec3 at(double t) const { return origin + t * direction; }
};

// A closed interval [t0, t1] of ray parameters; empty when t0 > t1.
struct Interval {
  double t0 = kInf;
  double t1 = -kInf;
  bool empty() const { return !(t0 <= t1); }
  double length() const { return empty() ? 0.0 : t1 - t0; }
  static Interval all() { return {-kInf, kInf}; }
};
Interval intersect(const Interval& a, const Interval& b);

// Position + unit quaternion. worldFromLocal() is the rigid transform it stands for.
struct Pose {
  glm::dvec3 position{0.0};
  glm::dquat orientation{1.0, 0.0, 0.0, 0.0};
  glm::dmat4 worldFromLocal() const;
  glm::dmat4 localFromWorld() const;
  glm::dvec3 axis(int i) const;  // world direction of local axis i (0 x, 1 y, 2 z)
  bool operator==(const Pose&) const = default;
};

// Quaternions from input must be unit length within this tolerance (|q| in [1-tol, 1+tol]); they
// are then renormalised exactly. Beyond it they are refused: a badly scaled quaternion is a bug
// in the sender, not noise.
constexpr double kQuaternionTolerance = 1e-3;

// Renormalises q when its norm is within kQuaternionTolerance of 1 and every component is finite;
// otherwise returns nothing and says why in *why.
std::optional<glm::dquat> renormalisedQuaternion(const glm::dquat& q, std::string* why = nullptr);

// Rotation about a unit axis (radians), and a rotation taking local +z to `direction`
// (up-vector `up` fixes the roll; any up not parallel to direction works).
glm::dquat quaternionFromAxisAngle(const glm::dvec3& axis, double radians);
glm::dquat quaternionLookAlong(const glm::dvec3& direction, const glm::dvec3& up);

bool isFinite(const glm::dvec3& v);

// Transforms a point / a direction by an affine 4x4.
inline glm::dvec3 transformPoint(const glm::dmat4& m, const glm::dvec3& p) {
  return glm::dvec3(m * glm::dvec4(p, 1.0));
}
inline glm::dvec3 transformVector(const glm::dmat4& m, const glm::dvec3& v) {
  return glm::dvec3(m * glm::dvec4(v, 0.0));
}

// The ray mapped by an affine transform, with the SAME parameter t (the direction is not
// renormalised), so intervals found in the target space are valid on the original ray.
Ray transformRayAffine(const glm::dmat4& m, const Ray& r);

// Robust slab test against the axis-aligned box [lo, hi]: IEEE infinities for axis-parallel rays,
// and a ray lying exactly in a face plane counts as inside that slab (never NaN).
Interval intersectAabb(const Ray& r, const glm::dvec3& lo, const glm::dvec3& hi);

}  // namespace lensroom
