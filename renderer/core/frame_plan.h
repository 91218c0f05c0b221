#pragma once
// One frame as both renderers plan it before they draw: the snapshot and settings checked, the
// user, the regions resolved (0-3 the user's own: context, trace, sculpt, focus; 4.. the shown
// lenses, each with its owner's focus assignment), and for each region the frame along which its
// slice depth and sub-volume planes are measured. The CPU reference (reference_renderer.cpp) and
// the GL raycaster (renderer/gl) draw from the same plan; what is left to each is how it samples.
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "renderer/core/math.h"
#include "renderer/core/renderer.h"
#include "renderer/core/scene.h"

namespace lensroom {

// The depth axis of a region: depth 0 .. 1 runs from local z = z0 to z = z1 of `localFromWorld`.
// A lens (and a shown lens, and the context's clip solid) measures along its own axis, from its
// back face at -size.z / 2 to its front face; the unclipped context along its dataset's voxel k,
// from -0.5 to dims.z - 0.5 (slices through voxel centres at depth (k + 0.5) / dims.z).
struct DepthFrame {
  glm::dmat4 localFromWorld{1.0};
  double z0 = 0.0, z1 = 1.0;
  // plane(), made from the solid or grid directly (a shader's uniform, in its own arithmetic;
  // equal to depthOf() within rounding).
  glm::dvec4 shaderPlane{0.0, 0.0, 1.0, 0.0};

  static DepthFrame ofSolid(const Solid& s);
  static DepthFrame ofGrid(const glm::dmat4& voxelFromWorld, int dimsZ);
  // The depth of a world point.
  double depthOf(const glm::dvec3& world) const;
  // The ray parameter where `r` crosses the plane at `depth` (NaN when the ray runs along it).
  double planeT(const Ray& r, double depth) const;
  // The same depth as a plane for a shader: depth = dot(xyz, p) + w.
  glm::dvec4 plane() const { return shaderPlane; }
};

// World -> the solid's unit frame (local coordinates / (size / 2)), where lens.cpp's
// intersections run.
glm::dmat4 unitFromWorld(const Solid& s);

struct PlannedRegion {
  Assignment assignment;
  // The region's data, when its mode shows anything (nullptr when hidden).
  const Dataset* dataset = nullptr;
  const TransferFunction* tf = nullptr;
  DepthFrame frame;
};

struct FramePlan {
  const Scene* scene = nullptr;
  const User* user = nullptr;
  TimeUs timeUs = 0;
  RegionGeometry geometry;
  RegionSet regions;                  // the user's own assignments, slice history applied
  std::vector<ShownLens> shown;       // the lenses the view shows, in precedence order
  std::vector<PlannedRegion> region;  // 4 + shown.size(): own regions, then the shown lenses
  int rowBegin = 0, rowEnd = 1;       // the rows drawn (RenderSettings::rowBegin)
  int width = 1, height = 1;          // the image: viewport x resolution scale, at least 1 x 1
};

// The image a viewport gives at a resolution scale: round(viewport * scale), at least 1 x 1.
Viewport imageSize(const Viewport& viewport, double resolutionScale);

// Throws std::invalid_argument naming what is wrong: no scene, a step or resolution scale that
// is not a finite number > 0, a scene that does not validate, an unknown user, rows that are not
// a band of the image.
FramePlan planFrame(const FrameSnapshot& snapshot, const RenderSettings& settings);

}  // namespace lensroom
