#include "renderer/core/depth_tool.h"

#include <algorithm>

namespace lensroom {

DepthToolNumbers depthToolNumbers(const glm::dvec3& viewAxis,
                                  const glm::dmat4& contextWorldFromVoxel, const glm::ivec3& dims,
                                  const Solid& lens, double subStart, double subEnd) {
  DepthToolNumbers n;
  double lo = kInf, hi = -kInf;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 v((c & 1) ? dims.x - 0.5 : -0.5, (c & 2) ? dims.y - 0.5 : -0.5,
                       (c & 4) ? dims.z - 0.5 : -0.5);
    const double d = glm::dot(transformPoint(contextWorldFromVoxel, v), viewAxis);
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  if (!(hi > lo)) return n;
  n.contextDepthMm = hi - lo;
  const double c = glm::dot(lens.pose.position, viewAxis);
  const double h = halfExtentAlong(lens, viewAxis);
  n.lensStart = (c - h - lo) / n.contextDepthMm;
  n.lensEnd = (c + h - lo) / n.contextDepthMm;
  n.lensFraction = n.lensEnd - n.lensStart;
  n.subvolumeStart = std::min(subStart, subEnd);
  n.subvolumeEnd = std::max(subStart, subEnd);
  n.valid = true;
  return n;
}

}  // namespace lensroom
