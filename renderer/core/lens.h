#pragma once
// Lenses and the convex solids that regions are made of (the lens, each trace pose, each saved
// sculpt pose, the context clip). Ray intersections are analytic and exact in double precision.
#include <array>
#include <cstdint>
#include <string>

#include "renderer/core/math.h"

namespace lensroom {

enum class SolidShape { Box, Cylinder, Sphere };
const char* solidShapeName(SolidShape s);
bool parseSolidShape(const std::string& name, SolidShape* out);

// A convex solid in its local frame, centred on the origin; `size` is the full extent in mm along
// local x, y, z. Box: [-size/2, size/2]. Cylinder: axis local z, length size.z, elliptic cross
// section with diameters size.x, size.y. Sphere: the ellipsoid with diameters size (a true sphere
// when all three are equal). Local +z is the lens axis (depth): depth fraction 0 is the face at
// z = -size.z/2 (the front, where the user looks in), 1 the face at z = +size.z/2.
struct Solid {
  SolidShape shape = SolidShape::Box;
  Pose pose;
  glm::dvec3 size{50.0};
  bool operator==(const Solid&) const = default;
};

// The ray's parameter interval inside the solid (closed; empty when missed). Exact: the ray is
// mapped to the solid's unit frame (local / (size/2)) with the same t, then slab / quadratic.
Interval intersectSolid(const Solid& s, const Ray& r);
bool containsPoint(const Solid& s, const glm::dvec3& world);

// Half-extent of the solid along a unit world direction (support function): the solid spans
// [c - h, c + h] along d where c = dot(position, d).
double halfExtentAlong(const Solid& s, const glm::dvec3& unitDirection);

// World point on the lens axis at a depth fraction (0 front face, 1 back face); the plane through
// it perpendicular to the axis is the slice plane at that depth.
glm::dvec3 pointAtDepth(const Solid& s, double depthFraction);

// Degrees of freedom that can be locked (a locked one keeps its value when a pose is applied).
struct DofLocks {
  std::array<bool, 3> translation{false, false, false};  // world x, y, z
  std::array<bool, 3> rotation{false, false, false};     // about the lens's local x, y, z
  bool any() const;
  bool operator==(const DofLocks&) const = default;
};

struct Lens {
  Solid solid;
  DofLocks locks;
  bool enabled = true;  // a disabled lens has no focus region (and records no trace)
  bool operator==(const Lens&) const = default;
};

// Applies a requested pose under the locks: locked translations keep the current coordinate;
// locked rotations keep the current orientation's component about that local axis (the
// requested rotation relative to the current one is decomposed as swing-twist: one locked axis
// removes exactly the twist about it; two locked keep only the twist about the free axis; with
// all three locked the orientation is unchanged, bit for bit).
Pose applyLocks(const Pose& current, const Pose& requested, const DofLocks& locks);

}  // namespace lensroom
