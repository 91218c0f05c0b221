#pragma once
// The carved field of SculptMethod::Field: the sculpt union as a distance field on a grid in the
// context dataset's voxel space (one node per voxel centre), so that a frame's cost does not grow
// with the number of saved poses.
//
// Node value = min over saved solids of a 1-Lipschitz lower bound of the solid's signed distance
// in mm (negative inside), clamped to +-clampMm: the exact distance for a box and for a round
// cylinder (the radial and axial distances combined as for any product of two sets); for an
// ellipsoid (|local / r| - 1) min(r) (r = half sizes: local -> local / r is (1 / min r)-Lipschitz),
// for an elliptic cylinder the same radial bound in the product. The union's field is the min.
//
// The shader (SCULPT_FIELD in shaders/raycast_sculpt_field.glsl) interpolates trilinearly.
// Trilinear weights average the nodes of a cell, each within its distance of a 1-Lipschitz
// function, so the interpolant is within half the cell diagonal of the function (plus |spacing|
// sqrt(3) / 256 for 8-bit filter weights): marginMm. The ray steps by max(|f| - marginMm,
// minStepMm), minStepMm = a sixth of a voxel. A step longer than minStepMm stays on one side of the
// true union (outside, |f| - margin is at most the distance to it; inside, at most the depth), and
// one that ends across a sign change is taken again as a minStepMm step, so every sign change is
// bracketed within minStepMm and then bisected to minStepMm / 8 and placed by the secant.
//
// Bound (boundMm()): with g = the smallest |grad| of the solids' bounds (1 for boxes, balls and
// round cylinders; min r / max r for ellipsoids and elliptic cylinders), the interpolant is
// negative on more than minStepMm of a ray around any point deeper than
// delta = (marginMm + minStepMm / 2 + minStepMm / 8) / g inside a saved solid, and positive around
// any point farther than delta from every saved solid, so such points are classified correctly:
// delta = 0.98 voxels at isotropic spacing with g = 1 (sub-voxel). Nearer the boundary, and in
// gaps between solids or features thinner than 2 delta, it may go either way; a point deep in the
// union but within delta of the faces of every solid holding it (a face shared by touching solids)
// is not covered, though node values within 1e-9 mm of 0 are stored as 0 so that a shared face
// through nodes stays inside. The union is only known inside the context dataset's box.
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
  void update(const std::vector<Solid>& saved, const Volume& context,
              const glm::dmat4& worldFromVoxel);

  GLuint texture() const { return texture_.id(); }
  // World -> texture coordinates (node (i, j, k) at ((i, j, k) + 0.5) / dims).
  const glm::dmat4& textureFromWorld() const { return textureFromWorld_; }
  double marginMm() const { return marginMm_; }
  // The stated bound above for a grid of this voxel spacing and gradient ratio g (<= 1).
  static double boundMm(const glm::dvec3& spacing, double g = 1.0);
  static double marginMmFor(const glm::dvec3& spacing);
  static double minStepMmFor(const glm::dvec3& spacing);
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
