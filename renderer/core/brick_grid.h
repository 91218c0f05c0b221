#pragma once
// Min/max over bricks of a dataset, and which bricks a transfer function makes visible: the data
// structure behind empty-space skipping. Pure (no GL), so it is tested anywhere and the GL
// raycaster uploads what it computes.
//
// A brick (bx, by, bz) owns the voxel-coordinate cube [b*size, (b+1)*size) per axis (voxel
// coordinates: voxel centres at integers). Its min/max covers voxels [b*size-1, (b+1)*size]
// clamped to the volume: one voxel of apron on each side, so every trilinear sample taken at a
// point inside the cube (which reads voxels floor(p) and floor(p)+1) and any sample nudged across
// the border by rounding reads only voxels the brick's range covers. Samples outside the volume
// clamp to the edge voxel, which the border bricks cover too.
#include <cstdint>
#include <functional>
#include <vector>

#include <glm/glm.hpp>

#include "renderer/core/volume.h"

namespace lensroom {

// Opacity as a piecewise-linear table over [domainMin, domainMax] (entries evenly spaced, the first
// at domainMin, the last at domainMax), clamped outside: how transfer functions reach the GPU.
struct OpacityTable {
  float domainMin = 0.0f;
  float domainMax = 1.0f;
  std::vector<float> opacity;  // at least one entry

  // The table's value at v (linear between entries, clamped to the end entries outside).
  float at(float v) const;
  // The exact maximum of the piecewise-linear function over [lo, hi] (lo <= hi): the end points
  // and every entry strictly inside.
  float maxOver(float lo, float hi) const;
};

class BrickGrid {
 public:
  static constexpr int kDefaultBrickSize = 8;

  BrickGrid() = default;
  // Computes every brick's min/max (with the apron). O(voxels).
  explicit BrickGrid(const Volume& volume, int brickSize = kDefaultBrickSize);

  int brickSize() const { return brickSize_; }
  glm::ivec3 bricks() const { return bricks_; }  // ceil(dims / brickSize) per axis
  std::size_t brickCount() const {
    return static_cast<std::size_t>(bricks_.x) * static_cast<std::size_t>(bricks_.y) *
           static_cast<std::size_t>(bricks_.z);
  }
  std::size_t index(int bx, int by, int bz) const {
    return (static_cast<std::size_t>(bz) * static_cast<std::size_t>(bricks_.y) +
            static_cast<std::size_t>(by)) *
               static_cast<std::size_t>(bricks_.x) +
           static_cast<std::size_t>(bx);
  }
  float minAt(int bx, int by, int bz) const { return min_[index(bx, by, bz)]; }
  float maxAt(int bx, int by, int bz) const { return max_[index(bx, by, bz)]; }
  const std::vector<float>& mins() const { return min_; }
  const std::vector<float>& maxs() const { return max_; }

  // One byte per brick (x fastest): 1 where `contributes(min, max)` says a value in the brick's
  // range may be visible, 0 where the brick is empty and may be skipped.
  std::vector<std::uint8_t> classify(
      const std::function<bool(float lo, float hi)>& contributes) const;
  // The same against an opacity table: a brick is empty iff its maximum opacity over [min, max]
  // is exactly 0.
  std::vector<std::uint8_t> classify(const OpacityTable& table) const;

 private:
  int brickSize_ = kDefaultBrickSize;
  glm::ivec3 bricks_{0};
  std::vector<float> min_;
  std::vector<float> max_;
};

}  // namespace lensroom
