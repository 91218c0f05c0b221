#include "renderer/core/brick_grid.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace lensroom {

float OpacityTable::at(float v) const {
  assert(!opacity.empty());
  const std::size_t n = opacity.size();
  if (n == 1 || !(domainMax > domainMin)) return opacity.front();
  const double t = (static_cast<double>(v) - domainMin) /
                   (static_cast<double>(domainMax) - domainMin) * static_cast<double>(n - 1);
  if (!(t > 0.0)) return opacity.front();  // also NaN
  if (t >= static_cast<double>(n - 1)) return opacity.back();
  const auto i = static_cast<std::size_t>(t);
  const double f = t - static_cast<double>(i);
  return static_cast<float>((1.0 - f) * opacity[i] + f * opacity[i + 1]);
}

float OpacityTable::maxOver(float lo, float hi) const {
  assert(!opacity.empty() && lo <= hi);
  float m = std::max(at(lo), at(hi));
  const std::size_t n = opacity.size();
  if (n == 1 || !(domainMax > domainMin)) return m;
  // Entries strictly inside (lo, hi): the maxima of a piecewise-linear function lie at its knots
  // or at the interval's ends.
  const double scale = static_cast<double>(n - 1) / (static_cast<double>(domainMax) - domainMin);
  const double tlo = (static_cast<double>(lo) - domainMin) * scale;
  const double thi = (static_cast<double>(hi) - domainMin) * scale;
  const double first = std::max(0.0, std::floor(tlo) + 1.0);
  const double last = std::min(static_cast<double>(n - 1), std::ceil(thi) - 1.0);
  for (double k = first; k <= last; k += 1.0) m = std::max(m, opacity[static_cast<std::size_t>(k)]);
  return m;
}

BrickGrid::BrickGrid(const Volume& volume, int brickSize) : brickSize_(brickSize) {
  if (brickSize < 1) throw std::invalid_argument("BrickGrid: brick size must be >= 1");
  const glm::ivec3 d = volume.dims;
  if (d.x < 1 || d.y < 1 || d.z < 1 || volume.voxels.size() != volume.voxelCount()) {
    throw std::invalid_argument("BrickGrid: empty volume or voxel count does not match dims");
  }
  bricks_ = (d + brickSize - 1) / brickSize;
  min_.assign(brickCount(), std::numeric_limits<float>::infinity());
  max_.assign(brickCount(), -std::numeric_limits<float>::infinity());

  // Per axis, the voxel range [lo, hi] each brick covers (apron of one voxel each side).
  auto range = [&](int b, int n, int& lo, int& hi) {
    lo = std::max(0, b * brickSize - 1);
    hi = std::min(n - 1, (b + 1) * brickSize);
  };
  for (int bz = 0; bz < bricks_.z; ++bz) {
    int z0, z1;
    range(bz, d.z, z0, z1);
    for (int by = 0; by < bricks_.y; ++by) {
      int y0, y1;
      range(by, d.y, y0, y1);
      for (int bx = 0; bx < bricks_.x; ++bx) {
        int x0, x1;
        range(bx, d.x, x0, x1);
        float lo = std::numeric_limits<float>::infinity();
        float hi = -std::numeric_limits<float>::infinity();
        for (int z = z0; z <= z1; ++z) {
          for (int y = y0; y <= y1; ++y) {
            const float* row = &volume.voxels[volume.index(0, y, z)];
            for (int x = x0; x <= x1; ++x) {
              lo = std::min(lo, row[x]);
              hi = std::max(hi, row[x]);
            }
          }
        }
        min_[index(bx, by, bz)] = lo;
        max_[index(bx, by, bz)] = hi;
      }
    }
  }
}

std::vector<std::uint8_t> BrickGrid::classify(
    const std::function<bool(float lo, float hi)>& contributes) const {
  std::vector<std::uint8_t> out(brickCount());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = contributes(min_[i], max_[i]) ? 1 : 0;
  return out;
}

std::vector<std::uint8_t> BrickGrid::classify(const OpacityTable& table) const {
  // A brick of only NaN samples has lo > hi (NaNs are ignored by the min/max): nothing to show.
  return classify([&](float lo, float hi) { return lo <= hi && table.maxOver(lo, hi) > 0.0f; });
}

}  // namespace lensroom
