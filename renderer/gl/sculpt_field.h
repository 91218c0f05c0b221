#pragma once
// The carved field of SculptMethod::Field: the sculpt union as a distance field on a grid in the
// context dataset's voxel space (one node per voxel centre), so that a frame's cost does not grow
// with the number of saved poses.
//
// Node value = min over saved solids of a 1-Lipschitz lower bound of the solid's signed distance
// in mm (negative inside), clamped to +-clampMm: the exact distance for a box; (|local / r| - 1)
// min(r) for an ellipsoid (r = half sizes: the map local -> local / r is (1 / min r)-Lipschitz);
// the larger of the radial and the axial bound for a cylinder. A min of such bounds bounds the
// union's distance on both sides. The shader (SCULPT_FIELD in shaders/raycast.glsl) interpolates
// trilinearly, which is within marginMm (the cell diagonal) of the function, sphere-traces by
// |f| - marginMm (never past a surface), steps by minStepMm close to one and places each crossing
// by the secant. Error bound: a boundary moves by at most marginMm / |grad f| (|grad f| = 1 for
// boxes, >= min r / max r for ellipsoids and cylinders); features thinner than minStepMm may be
// missed; the union is only known inside the context dataset's box.
//
// Updated when the saved list changes: a list that extends the one applied adds only the new
// solids (each touches the nodes of its bounding box grown by clampMm); any other change rebuilds.
#include <GL/glcorearb.h>

#include <cstddef>
#include <vector>

#include "renderer/core/lens.h"
#include "renderer/core/volume.h"
#include "renderer/gl/gl_objects.h"

namespace lensroom::gl {

// The lower bound described above for one solid at world point p (mm).
double solidDistanceBound(const Solid& s, const glm::dvec3& p);

class SculptField {
 public:
  // Makes the field describe `saved` on the grid of `context` placed by worldFromVoxel.
  void update(const std::vector<Solid>& saved, const Volume& context, const glm::dmat4& worldFromVoxel);

  GLuint texture() const { return texture_.id(); }
  // World -> texture coordinates (node (i, j, k) at ((i, j, k) + 0.5) / dims).
  const glm::dmat4& textureFromWorld() const { return textureFromWorld_; }
  double marginMm() const { return marginMm_; }
  double minStepMm() const { return minStepMm_; }
  std::size_t solidsApplied() const { return applied_.size(); }
  // Nodes written by the last update() (its cost).
  std::size_t lastNodesTouched() const { return lastTouched_; }

 private:
  void apply(const Solid& s);

  Texture texture_;
  const Volume* volume_ = nullptr;
  glm::dmat4 worldFromVoxel_{1.0};
  glm::dmat4 voxelFromWorld_{1.0};
  glm::dmat4 textureFromWorld_{1.0};
  glm::ivec3 dims_{0};
  std::vector<float> nodes_;
  std::vector<Solid> applied_;
  double clampMm_ = 0.0, marginMm_ = 0.0, minStepMm_ = 0.0;
  std::size_t lastTouched_ = 0;
};

}  // namespace lensroom::gl
