#include "renderer/core/volume.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lensroom {

const char* voxelTypeName(VoxelType t) {
  switch (t) {
    case VoxelType::UInt8:
      return "uint8";
    case VoxelType::Int8:
      return "int8";
    case VoxelType::UInt16:
      return "uint16";
    case VoxelType::Int16:
      return "int16";
    case VoxelType::UInt32:
      return "uint32";
    case VoxelType::Int32:
      return "int32";
    case VoxelType::Float32:
      return "float32";
    case VoxelType::Float64:
      return "float64";
  }
  return "unknown";
}

glm::dvec3 Volume::spacing() const {
  return {glm::length(glm::dvec3(worldFromVoxel[0])), glm::length(glm::dvec3(worldFromVoxel[1])),
          glm::length(glm::dvec3(worldFromVoxel[2]))};
}

void Volume::updateRange() {
  if (voxels.empty()) {
    minValue = maxValue = 0.0f;
    return;
  }
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float v : voxels) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  minValue = lo;
  maxValue = hi;
}

}  // namespace lensroom

namespace lensroom {

std::string orientationCode(const glm::dmat4& worldFromVoxel) {
  static const char kPositive[3] = {'R', 'A', 'S'};
  static const char kNegative[3] = {'L', 'P', 'I'};
  std::string code(3, '?');
  bool used[3] = {false, false, false};
  for (int axis = 0; axis < 3; ++axis) {
    const glm::dvec3 dir(worldFromVoxel[axis]);
    int best = 0;
    for (int w = 1; w < 3; ++w)
      if (std::abs(dir[w]) > std::abs(dir[best])) best = w;
    if (used[best] || dir[best] == 0.0 || !std::isfinite(dir[best])) continue;
    used[best] = true;
    code[static_cast<std::size_t>(axis)] = dir[best] > 0 ? kPositive[best] : kNegative[best];
  }
  return code;
}

WorldBounds worldBounds(const Volume& volume) {
  WorldBounds b;
  b.lo = glm::dvec3(std::numeric_limits<double>::infinity());
  b.hi = -b.lo;
  const glm::dvec3 lo(-0.5), hi = glm::dvec3(volume.dims) - 0.5;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec4 corner((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z,
                            1.0);
    const glm::dvec3 w(volume.worldFromVoxel * corner);
    b.lo = glm::min(b.lo, w);
    b.hi = glm::max(b.hi, w);
  }
  return b;
}

}  // namespace lensroom
