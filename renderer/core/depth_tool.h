#pragma once
// The depth tool of Figure 3-6: where the lens sits within the context's depth along the view
// axis, and which part of the lens the sub-volume spans.
#include "renderer/core/camera.h"
#include "renderer/core/lens.h"

namespace lensroom {

struct DepthToolNumbers {
  bool valid = false;           // false when there is no context dataset or no lens
  double contextDepthMm = 0.0;  // extent of the context dataset's box along the view axis
  // The lens's extent along the view axis as fractions of the context depth, measured from the
  // context's front (the end nearest the camera); may fall outside [0, 1] when the lens sticks out.
  double lensStart = 0.0;
  double lensEnd = 0.0;
  double lensFraction = 0.0;  // (lensEnd - lensStart): the dark grey part of the pie
  // The sub-volume as fractions of the lens depth (the lens axis, 0 front face, 1 back face):
  // the green part. For a slice both are the slice depth.
  double subvolumeStart = 0.0;
  double subvolumeEnd = 0.0;
};

// viewAxis: the camera's forward direction (unit). contextBox: the context dataset's corners.
DepthToolNumbers depthToolNumbers(const glm::dvec3& viewAxis,
                                  const glm::dmat4& contextWorldFromVoxel,
                                  const glm::ivec3& contextDims, const Solid& lens,
                                  double subvolumeStart, double subvolumeEnd);

}  // namespace lensroom
