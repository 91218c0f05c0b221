#pragma once
// Which regions each pixel's ray meets: the CPU side of the region-mask check that holds a fast
// renderer's segmentation against regions.h segmentRay() pixel for pixel (tests/gl).
//
// Bit r (1 << Region) is set when segmentRay() over [0, inf) gives the ray a segment of region r
// (zero-length pieces are dropped there). The mask is purely geometric: it does not depend on
// datasets, boxes, modes or transfer functions, so a mismatch means the segmentation differs.
#include <cstdint>
#include <vector>

#include "renderer/core/renderer.h"

namespace lensroom {

struct RegionMask {
  int width = 0, height = 0;
  std::vector<std::uint8_t> bits;  // row 0 at the top, as Image
  std::uint8_t at(int x, int y) const { return bits[static_cast<std::size_t>(y) * width + x]; }
};

// The mask of `snapshot`'s user's view at width x height (the snapshot's time and geometry).
// Throws std::invalid_argument for an unknown user or a non-positive size.
RegionMask regionMask(const FrameSnapshot& snapshot, int width, int height);

// Pixels whose 3x3 neighbourhood (clamped at the border) holds one mask value only: away from
// region edges, where a float and a double segmentation may disagree by a pixel.
bool awayFromEdges(const RegionMask& m, int x, int y);

}  // namespace lensroom
