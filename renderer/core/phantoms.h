#pragma once
// Deterministic synthetic volumes for tests, benchmarks and the user-study scenes of the
// dissertation's chapter 5. Every phantom is a 1 mm grid centred on the world origin (axes RAS),
// so world (0,0,0) is the grid centre. Same name and size -> the same voxels, on every machine
// (no std:: distributions: their output is implementation-defined).
//
//  name          default grid  contents (values)
//  gap-cubes     128^3   study 1: two pairs of 24^3 cubes stacked along k (the depth axis, world
//                        +z); pair A (i 20..43) has a 25-voxel gap (k 27..50 and 76..99), pair B
//                        (i 84..107) touches (k 40..63 and 64..87); all j 52..75; value 200
//  distractors   128^3   study 2: 3 large cubes (16^3, value 250) and 3 large spheres (radius 8,
//                        value 200) among 24 small cubes (6^3) and spheres (radius 3) that are
//                        "red" (value 100) or "blue" (value 150); all centred on the plane k = 64
//  sculpt        128^3   study 3: a context ellipsoid of tissue (value 80, radii 56/48/52) with a
//                        skull-like shell (value 160, 4 voxels thick); a small entry cube (6^3,
//                        value 255) on its anterior surface (+j) at i = 64, k = 64; the target cube
//                        (16^3, value 255) 28 voxels deeper along -j
//  shepp-logan   128^3   3D modified Shepp-Logan head (Toft's ten ellipsoids), values 0..1, float
//  slab          64^3    constant density 1 for k in [16, 48) across all i, j; 0 elsewhere
//  sphere        64^3    value 1 where the voxel centre lies within 24 voxels of the grid centre
#include <filesystem>
#include <string>
#include <vector>

#include "renderer/core/volume.h"

namespace lensroom::phantoms {

std::vector<std::string> names();

// The stress suite's volumes too large to commit (tests/stress/*.json name them as
// "generated/<name>.nii"; ./lensroom data writes them there): smooth fields in [0, 1] on 1 mm grids
// centred on the origin.
//   flat-512x512x2    a box 256 times wider than it is deep
//   needle-4x4x2000   two thousand samples along one axis, four across
std::vector<std::string> stressNames();
// A volume of `dims` on a 1 mm grid centred on the origin with voxel (i, j, k) = f(i, j, k).
template <typename F>
Volume fromFunction(glm::ivec3 dims, F f) {
  Volume v;
  v.dims = dims;
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[3] = glm::dvec4(-(glm::dvec3(dims) - 1.0) * 0.5, 1.0);
  v.voxels.resize(v.voxelCount());
  for (int k = 0; k < dims.z; ++k) {
    for (int j = 0; j < dims.y; ++j) {
      for (int i = 0; i < dims.x; ++i) v.voxels[v.index(i, j, k)] = static_cast<float>(f(i, j, k));
    }
  }
  v.updateRange();
  return v;
}
// Throws std::invalid_argument for an unknown name.
Volume stressVolume(const std::string& name);

// `size` 0 keeps the default grid (see the table); otherwise a cubic grid of that many voxels per
// axis with every object scaled by size / default. Throws std::invalid_argument for an unknown
// name or a size below 8.
Volume make(const std::string& name, int size = 0);

Volume gapCubes(int size = 128);
Volume distractors(int size = 128);
Volume sculpt(int size = 128);
Volume sheppLogan(int size = 128);
Volume slab(int size = 64, int kBegin = 16, int kEnd = 48, float density = 1.0f);
Volume sphere(int size = 64, double radius = 24.0, float value = 1.0f);

}  // namespace lensroom::phantoms
