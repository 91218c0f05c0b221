#pragma once
// Screen tiles of the frame and, per tile, the solids (lens, trace and sculpt poses) whose
// projection may cover one of its pixel centres: the ray of a pixel then intersects only its
// tile's solids instead of all of them (shaders/raycast.glsl, SolidTiles). Conservative: a solid
// is left out of a tile only when the bounding rectangle of its projected box corners, grown by
// one pixel, misses the tile; a solid with a corner at or behind the eye plane (perspective) is in
// every tile. Order within a tile is the solids' order, so a per-ray result that depends on order
// (the parity baseline's float sum and hit cap) is the one all solids would give.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "renderer/core/camera.h"
#include "renderer/core/lens.h"

namespace lensroom::gl {

struct SolidTiles {
  int tileSize = 16;  // pixels per tile side
  int tilesX = 0,
      tilesY = 0;  // tile (tx, ty) holds GL pixels [tx T, tx T + T) x [ty T, ty T + T), y up
  // data[2 t], data[2 t + 1] = offset (into data) and count of tile t = ty tilesX + tx; then the
  // solid indices of every tile.
  std::vector<std::uint32_t> data;
};

// Bins `solids` for a width x height image of `camera` (camera.h pixelRay(); GL row 0 is the
// bottom image row). When the lists would hold more than kMaxTileEntries indices (16 MiB), one
// tile covers the whole image (every solid in it, in order).
inline constexpr std::size_t kMaxTileEntries = std::size_t{4} << 20;
SolidTiles binSolids(const std::vector<Solid>& solids, const Camera& camera, int width, int height,
                     int tileSize = 16);

}  // namespace lensroom::gl
