#pragma once
// A scalar volume on a regular grid, placed in world space (millimetres, RAS) by worldFromVoxel.
// This is the type every loader produces and every renderer samples.
#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace lensroom {

// The type the data had in its file (samples are always held as float, in the data's own units:
// Hounsfield units for CT, after scl_slope/RescaleSlope).
enum class VoxelType { UInt8, Int8, UInt16, Int16, UInt32, Int32, Float32, Float64 };

const char* voxelTypeName(VoxelType t);

struct Volume {
  glm::ivec3 dims{0};  // voxels along i, j, k
  // Voxel index (i, j, k) of a voxel centre -> world position in mm (RAS). Voxel (0,0,0)'s
  // centre maps to worldFromVoxel * (0,0,0,1).
  glm::dmat4 worldFromVoxel{1.0};
  std::vector<float> voxels;  // i fastest, then j, then k; values in data units
  VoxelType storedType = VoxelType::Float32;
  float minValue = 0.0f;  // over all voxels
  float maxValue = 0.0f;

  std::size_t voxelCount() const {
    return static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y) *
           static_cast<std::size_t>(dims.z);
  }
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * static_cast<std::size_t>(dims.y) +
            static_cast<std::size_t>(j)) *
               static_cast<std::size_t>(dims.x) +
           static_cast<std::size_t>(i);
  }
  float at(int i, int j, int k) const { return voxels[index(i, j, k)]; }

  // Length of each voxel axis in world mm (the columns of worldFromVoxel).
  glm::dvec3 spacing() const;
  // Recomputes minValue/maxValue from voxels (NaN samples are ignored).
  void updateRange();
  // Bytes held by the samples (float each).
  std::size_t bytes() const { return voxelCount() * sizeof(float); }
};

// Anatomical direction each voxel axis points to, nibabel's aff2axcodes convention: one letter per
// axis from R/L, A/P, S/I for the world axis with the largest component ("RAS" for identity,
// "LAS" for the SPM templates). '?' where two axes point the same way (a degenerate matrix).
std::string orientationCode(const glm::dmat4& worldFromVoxel);

// Axis-aligned world box around the whole grid, voxel edges included (half a voxel beyond the
// outermost centres along every axis).
struct WorldBounds {
  glm::dvec3 lo{0.0}, hi{0.0};
};
WorldBounds worldBounds(const Volume& volume);

}  // namespace lensroom
