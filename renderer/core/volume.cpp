#include "renderer/core/volume.h"

#include <algorithm>
#include <limits>

namespace lensroom {

const char* voxelTypeName(VoxelType t) {
  switch (t) {
    case VoxelType::UInt8: return "uint8";
    case VoxelType::Int8: return "int8";
    case VoxelType::UInt16: return "uint16";
    case VoxelType::Int16: return "int16";
    case VoxelType::UInt32: return "uint32";
    case VoxelType::Int32: return "int32";
    case VoxelType::Float32: return "float32";
    case VoxelType::Float64: return "float64";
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
