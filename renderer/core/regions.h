#pragma once
// The four regions of the framework, what each renders (its assignment), and the exact split of
// a ray into region segments. The classification here is the definition the GL raycaster mirrors.
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/lens.h"
#include "renderer/core/transfer_function.h"

namespace lensroom {

enum class Region { Context = 0, Trace = 1, Sculpt = 2, Focus = 3 };  // value = precedence
const char* regionName(Region r);
bool parseRegion(const std::string& name, Region* out);

enum class Mode { Volume, Slice, Subvolume, Hidden };
const char* modeName(Mode m);
bool parseMode(const std::string& name, Mode* out);

// What one region renders.
//  - Volume: front-to-back direct volume rendering of `dataset` through `transferFunction`.
//  - Slice: one opaque sample where the ray crosses the slice plane inside the region: the plane
//    perpendicular to the region's frame axis at `sliceDepth` (a fraction of the frame depth,
//    0 front, 1 back). Colour: grey by `windowLevel` (or the TF's colour when sliceUsesTf, or the
//    label colour for a label map).
//  - Subvolume: Volume between the planes at subvolumeFront and subvolumeBack (fractions; the
//    renderer orders them), then the back plane's slice (grey, opaque) behind it. With chromadepth
//    each volume sample's TF colour is multiplied by (1-u, 0, u), u = 0 at the front plane and 1 at
//    the back plane (u measured along the frame axis); the back slice stays grey.
//  - Hidden: the region contributes nothing (carving; "no context").
// The frame of the focus, trace and sculpt regions is the current lens (its local z is the
// axis); the context's frame is the context clip solid when there is one, else the context
// dataset's voxel grid (axis k, depth 0 at k = -0.5, 1 at k = dims.z - 0.5).
struct Assignment {
  std::string dataset;           // dataset id
  std::string transferFunction;  // transfer function id
  Mode mode = Mode::Volume;
  double sliceDepth = 0.5;           // [0, 1]
  double subvolumeFront = 0.0;       // [0, 1]
  double subvolumeBack = 1.0;        // [0, 1]
  bool subvolumeFromHistory = true;  // at snapshot time the slice history sets depth and planes
  bool chromadepth = false;
  bool shading = true;  // Phong shading of volume samples
  bool sliceUsesTf = false;
  WindowLevel windowLevel;
  bool operator==(const Assignment&) const = default;
};

// Trace blending over context (dissertation eq. 4.1, 4.2), applied to premultiplied RGBA of each
// trace segment: rgba = (1 - w) rgba_context + w rgba_trace, w = wUser (1 - wDistance).
// wDistance (per pixel) = clamp(d / distanceFalloffMm, 0, 1) where d is the distance in mm from
// the current lens centre to the pixel's ray (the line through the ray, perpendicular distance);
// when distanceWeight is off, wDistance = 0.
struct TraceBlend {
  double wUser = 0.5;  // [0, 1]
  bool distanceWeight = true;
  double distanceFalloffMm = 150.0;  // > 0
  bool operator==(const TraceBlend&) const = default;
};
double traceWeight(const TraceBlend& b, const Ray& pixelRay, const glm::dvec3& lensCentre);
double pointLineDistance(const glm::dvec3& p, const Ray& r);

// A user's region assignments plus the context clip.
struct RegionSet {
  std::array<Assignment, 4> assignment;  // indexed by Region
  std::optional<Solid> contextClip;      // context = context dataset box ∩ clip
  TraceBlend traceBlend;
  Assignment& operator[](Region r) { return assignment[static_cast<int>(r)]; }
  const Assignment& operator[](Region r) const { return assignment[static_cast<int>(r)]; }
  bool operator==(const RegionSet&) const = default;
};

// How the sculpt union is evaluated. Exact (default): integer counts of entries minus exits over
// sorted endpoints. ParityFloat: the dissertation's section 4.2 method, a float parity adding
// c = 1/n per front face and subtracting c per back face, inside while parity > 0; kept as the
// baseline (n additions of 1/n in float need not return to exactly 0). Field: the GL renderer
// reads the union from a carved distance field in volume space (per-frame cost independent of the
// count, boundary within a stated sub-voxel bound, docs/sculpting.md); the reference renders the
// exact union for it, the truth the field is measured against.
enum class SculptMethod { Exact, ParityFloat, Field };

// The geometry of the regions at one instant, in world space.
struct RegionGeometry {
  std::optional<Solid> focus;  // the current lens (absent: no focus region)
  // Other users' lenses shown in this view (User::showsLensesOf, the bird's-eye view): each is a
  // focus region of its own with its owner's assignment, in precedence order (index 0 first).
  std::vector<Solid> lenses;
  std::vector<Solid> trace;   // past lens poses in the trace span
  std::vector<Solid> sculpt;  // saved lens poses
  SculptMethod sculptMethod = SculptMethod::Exact;
};

// Region at a world point: Focus if inside the lens; else Focus if inside a shown lens (the first
// containing it; *shownLens = its index, else -1); else Sculpt if inside any saved solid; else
// Trace if inside any trace solid; else Context. (Closed solids: a point on a face is inside.)
Region classifyPoint(const RegionGeometry& g, const glm::dvec3& world, int* shownLens = nullptr);

struct RegionSegment {
  double t0 = 0.0;
  double t1 = 0.0;
  Region region = Region::Context;
  int shownLens = -1;  // region Focus inside a shown lens: its index in RegionGeometry::lenses
};

// The ray [tMin, tMax] cut into maximal segments of constant region, in order, covering the
// whole range (context included). Exact: each solid contributes its analytic interval; a sweep
// over the sorted endpoints keeps an integer count per region (entries before exits at equal t),
// so unions of any number of overlapping solids are exact, and a segment's region is the
// highest-precedence region with a positive count: the own lens, then the shown lenses in their
// order, then sculpt, trace, context. Zero-length pieces are dropped.
std::vector<RegionSegment> segmentRay(const RegionGeometry& g, const Ray& r, double tMin,
                                      double tMax);

}  // namespace lensroom
