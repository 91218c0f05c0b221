#include "renderer/core/region_mask.h"

#include <algorithm>
#include <stdexcept>

#include "renderer/core/camera.h"
#include "renderer/core/regions.h"
#include "renderer/core/scene.h"

namespace lensroom {

RegionMask regionMask(const FrameSnapshot& snapshot, int width, int height) {
  if (!snapshot.scene) throw std::invalid_argument("region mask: snapshot has no scene");
  if (width <= 0 || height <= 0) throw std::invalid_argument("region mask: size must be positive");
  const User* user = snapshot.scene->findUser(snapshot.userId);
  if (user == nullptr)
    throw std::invalid_argument("region mask: unknown user \"" + snapshot.userId + "\"");
  const RegionGeometry geom = regionGeometryAt(*snapshot.scene, *user, snapshot.timeUs);
  RegionMask m;
  m.width = width;
  m.height = height;
  m.bits.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const Ray ray = pixelRay(user->camera, width, height, x, y);
      std::uint8_t bits = 0;
      for (const RegionSegment& s : segmentRay(geom, ray, 0.0, kInf)) {
        if (s.t1 > s.t0)
          bits = static_cast<std::uint8_t>(bits | (1u << static_cast<unsigned>(s.region)));
      }
      m.bits[static_cast<std::size_t>(y) * width + x] = bits;
    }
  }
  return m;
}

bool awayFromEdges(const RegionMask& m, int x, int y) {
  const std::uint8_t v = m.at(x, y);
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int nx = std::clamp(x + dx, 0, m.width - 1), ny = std::clamp(y + dy, 0, m.height - 1);
      if (m.at(nx, ny) != v) return false;
    }
  }
  return true;
}

}  // namespace lensroom
