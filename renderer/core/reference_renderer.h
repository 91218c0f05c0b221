#pragma once
// The CPU reference raycaster: double precision, exact region intervals, multi-threaded over
// tiles and deterministic (each pixel depends only on the snapshot, never on the thread that ran
// it). Slow is fine: it is the truth every fast path is measured against.
#include "renderer/core/renderer.h"

namespace lensroom {

class ReferenceRenderer final : public Renderer {
 public:
  std::string name() const override { return "cpu"; }
  RenderResult render(const FrameSnapshot& snapshot, const RenderSettings& settings) override;
};

// Composites one ray exactly as render() does for pixel (x, y): premultiplied rgb + alpha before
// the background, and the samples it took. For tests and for the GL helper's debugging.
struct RayResult {
  glm::dvec3 rgb{0.0};
  double alpha = 0.0;
  std::int64_t samples = 0;
};
RayResult traceReferencePixel(const FrameSnapshot& snapshot, const RenderSettings& settings,
                              int width, int height, double x, double y);

}  // namespace lensroom
