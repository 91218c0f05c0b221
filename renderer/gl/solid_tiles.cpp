#include "renderer/gl/solid_tiles.h"

#include <algorithm>
#include <cmath>

namespace lensroom::gl {

SolidTiles binSolids(const std::vector<Solid>& solids, const Camera& camera, int width, int height,
                     int tileSize) {
  SolidTiles out;
  out.tileSize = tileSize;
  out.tilesX = (width + tileSize - 1) / tileSize;
  out.tilesY = (height + tileSize - 1) / tileSize;
  const int numTiles = out.tilesX * out.tilesY;
  const glm::dmat4 viewFromWorld = camera.viewFromWorld();
  const double aspect = static_cast<double>(width) / height;
  const bool perspective = camera.projection == Projection::Perspective;
  const double th = std::tan(glm::radians(camera.fovYDegrees) * 0.5);
  const double hh = camera.orthoHeightMm * 0.5;
  // Tile rectangles per solid: [x0, x1] x [y0, y1] in tiles (inclusive); x0 > x1 when off screen.
  std::vector<glm::ivec4> rect(solids.size());
  std::vector<std::uint32_t> count(static_cast<std::size_t>(numTiles), 0);
  for (std::size_t s = 0; s < solids.size(); ++s) {
    const Solid& solid = solids[s];
    const glm::dmat4 worldFromLocal = solid.pose.worldFromLocal();
    const glm::dvec3 half = 0.5 * solid.size;
    double xLo = kInf, xHi = -kInf, yLo = kInf, yHi = -kInf;
    bool everywhere = false;
    for (int c = 0; c < 8 && !everywhere; ++c) {
      const glm::dvec3 local((c & 1) ? half.x : -half.x, (c & 2) ? half.y : -half.y,
                             (c & 4) ? half.z : -half.z);
      const glm::dvec3 q = transformPoint(viewFromWorld, transformPoint(worldFromLocal, local));
      double u, v;
      if (perspective) {
        // In front of the eye: z < 0 (view space looks along -z), kept away from 0.
        if (!(q.z < -1e-9 * (1.0 + std::fabs(q.x) + std::fabs(q.y)))) {
          everywhere = true;
          break;
        }
        u = q.x / (-q.z * th * aspect);
        v = q.y / (-q.z * th);
      } else {
        u = q.x / (hh * aspect);
        v = q.y / hh;
      }
      // GL pixel coordinates (pixel centres at i + 0.5, y up).
      const double x = (u + 1.0) * 0.5 * width, y = (v + 1.0) * 0.5 * height;
      xLo = std::min(xLo, x);
      xHi = std::max(xHi, x);
      yLo = std::min(yLo, y);
      yHi = std::max(yHi, y);
    }
    glm::ivec4 r(0, out.tilesX - 1, 0, out.tilesY - 1);
    if (std::isnan(xLo + xHi + yLo + yHi)) everywhere = true;
    if (!everywhere) {
      // One pixel of slack for the float rays of the shader.
      auto tileOf = [&](double p) {
        return static_cast<int>(std::floor(std::clamp(p, -1e9, 1e9) / tileSize));
      };
      r = glm::ivec4(std::max(tileOf(xLo - 1.0), 0), std::min(tileOf(xHi + 1.0), out.tilesX - 1),
                     std::max(tileOf(yLo - 1.0), 0), std::min(tileOf(yHi + 1.0), out.tilesY - 1));
    }
    rect[s] = r;
    for (int ty = r.z; ty <= r.w; ++ty) {
      for (int tx = r.x; tx <= r.y; ++tx) ++count[static_cast<std::size_t>(ty * out.tilesX + tx)];
    }
  }
  // Many solids over many tiles (a camera inside thousands of saved poses): the lists would cost
  // more memory than the culling saves, so one tile covers the image instead.
  std::size_t entries = 0;
  for (std::uint32_t c : count) entries += c;
  if (entries > kMaxTileEntries && numTiles > 1) {
    return binSolids(solids, camera, width, height, std::max(width, height));
  }
  out.data.assign(static_cast<std::size_t>(2 * numTiles), 0);
  std::uint32_t offset = static_cast<std::uint32_t>(2 * numTiles);
  for (int t = 0; t < numTiles; ++t) {
    out.data[static_cast<std::size_t>(2 * t)] = offset;
    offset += count[static_cast<std::size_t>(t)];
  }
  out.data.resize(offset);
  std::vector<std::uint32_t> fill(static_cast<std::size_t>(numTiles), 0);
  for (std::size_t s = 0; s < solids.size(); ++s) {
    const glm::ivec4 r = rect[s];
    for (int ty = r.z; ty <= r.w; ++ty) {
      for (int tx = r.x; tx <= r.y; ++tx) {
        const auto t = static_cast<std::size_t>(ty * out.tilesX + tx);
        out.data[out.data[2 * t] + fill[t]++] = static_cast<std::uint32_t>(s);
      }
    }
  }
  for (int t = 0; t < numTiles; ++t)
    out.data[static_cast<std::size_t>(2 * t + 1)] = fill[static_cast<std::size_t>(t)];
  return out;
}

}  // namespace lensroom::gl
