#pragma once
// The one renderer interface. Two implementations: the CPU reference (reference_renderer.h, the
// ground truth) and the GL raycaster (renderer/gl), held against it pixel by pixel.
//
// What a frame means (every implementation follows this; the reference is its executable form):
//  * Rays: camera.h pixelRay(): pixel centres, row 0 at the top, t in world mm from t = 0.
//  * Regions along the ray: regions.h segmentRay() (exact intervals, precedence
//    focus > shown lenses > sculpt > trace > context). A shown lens (another user's, User::
//    showsLensesOf: the bird's-eye view) is rendered exactly as its owner's focus region: the
//    owner's focus assignment with the owner's slice history at the frame's time, the owner's lens
//    as the frame of its slice and sub-volume planes. The context segments are further limited to
//    the context dataset's box (voxel extents [-0.5, dims - 0.5]) and the context clip solid; every
//    region samples its own dataset only inside that dataset's box. A piece [a, b] no longer than
//    the rounding of its ends, 1e-12 (1 + max|origin_i| + |a| + |b|) mm, is a sliver between
//    coincident faces and contributes nothing.
//  * Step: `RenderSettings::step` is in voxels of the finest dataset of the scene
//    (Scene::finestSpacingMm()); stepMm = step * finest spacing. Within each piece of ray where
//    one assignment applies ([a, b] after all clipping), n = max(1, ceil((b - a) / stepMm)) samples
//    are taken at a + (k + 0.5) (b - a) / n, k = 0..n-1: the actual step s = (b - a) / n <= stepMm,
//    so every piece is integrated over exactly its length (a constant-density slab of thickness L
//    gives exactly 1 - (1 - alpha)^(L / ref) at any step).
//  * Sampling: world -> each dataset's voxel space (inverse of registration * worldFromVoxel);
//    trilinear over voxel centres with indices clamped to the volume (labels: nearest).
//  * Classification: TF in the data's units (transfer_function.h). Opacity correction:
//    alpha' = 1 - (1 - alpha)^(s / Scene::opacityReferenceMm).
//  * Shading (volume samples with alpha > 0 and Assignment::shading): gradient by central
//    differences of the trilinear field at +-1 voxel along each voxel axis (g_v), world gradient
//    g_w = transpose(inverse(M)) g_v with M the 3x3 linear part of world-from-voxel; normal
//    N = -g_w / |g_w| (unshaded when |g_w| < 1e-9 per mm). Phong, two-sided:
//    c' = c (ambient + diffuse sum_L |N.L|) + specular sum_L |N.H|^shininess (H = half vector of
//    L and the direction to the eye, -ray direction), each light's colour multiplying its terms.
//    Label maps (TransferFunction::Kind::Labels) are not shaded.
//  * Slices: the plane's crossing t counts when it lies in the piece [a, b] (clipped to the box),
//    closed and widened by the same rounding, so a slice on its region's own face (depth 0 or 1)
//    is drawn on every pixel, not on the pixels where rounding happens to favour it.
//  * Compositing: front to back, premultiplied: C += (1 - A) a c; A += (1 - A) a. Slice samples are
//    opaque (a = 1). Trace pieces: context and trace each composited over the piece, then blended
//    (premultiplied RGBA) with w (regions.h TraceBlend) and composited into the ray.
//  * Early termination when A >= RenderSettings::earlyTermination.
//  * Output: opaque RGBA8, rgb = C + (1 - A) background, alpha 255; 8-bit value =
//    round(clamp(x, 0, 1) * 255). Not gamma encoded (linear values are written as they are).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "renderer/core/depth_tool.h"
#include "renderer/core/image.h"
#include "renderer/core/scene.h"

namespace lensroom {

// An immutable copy of everything a frame needs, taken at a frame boundary.
struct FrameSnapshot {
  std::shared_ptr<const Scene> scene;
  std::string userId;  // whose view (lens, camera, regions)
  TimeUs timeUs = 0;   // the session time the frame shows
  Viewport viewport;   // image size before RenderSettings::resolutionScale
};
// A snapshot of `scene` for user `userId` at the scene's own clock reading and viewport.
FrameSnapshot makeSnapshot(const Scene& scene, const std::string& userId);

struct RenderSettings {
  double step = 0.5;                // voxels of the finest dataset; > 0
  double resolutionScale = 1.0;     // image = round(viewport * scale), at least 1x1
  double earlyTermination = 0.999;  // stop a ray when its opacity reaches this (> 1: never)
  bool shading = true;              // global switch (AND with each assignment's)
  bool traceBlending = true;        // off: trace drawn with w = 1 (no context in the trace)
  int threads = 0;                  // 0: hardware concurrency
  int tileSize = 16;                // pixels per tile side (work unit of the threads)
  // Only image rows [rowBegin, rowEnd) (row 0 at the top; rowEnd 0: to the last row): the result
  // is that band, width x (rowEnd - rowBegin), each pixel exactly as in the whole frame. A long
  // frame drawn in pieces between other views' frames (the server's full-quality frames).
  int rowBegin = 0;
  int rowEnd = 0;
};

struct RenderStats {
  std::int64_t samples = 0;  // volume and slice samples taken (gradient taps not counted)
  double ms = 0.0;           // wall time of render()
  int width = 0;             // the whole image's (a band is part of it: RenderSettings::rowBegin)
  int height = 0;
};

struct RenderResult {
  Image image;
  RenderStats stats;
  DepthToolNumbers depth;
};

class Renderer {
 public:
  virtual ~Renderer() = default;
  virtual std::string name() const = 0;
  // Throws std::invalid_argument for a snapshot that cannot be rendered (unknown user, missing
  // dataset), never renders half a frame.
  virtual RenderResult render(const FrameSnapshot& snapshot, const RenderSettings& settings) = 0;
  // Whether render() of this frame would start drawing at once. A renderer that builds something
  // per kind of frame (the GL raycaster's shader variants) may start building it in the
  // background here and answer false until it is built; render() of such a frame still works, but
  // waits for the build. A frame that cannot be rendered at all answers true (render() says why).
  virtual bool prepare(const FrameSnapshot& /*snapshot*/, const RenderSettings& /*settings*/) {
    return true;
  }
  // As prepare(), for a frame nobody waits for yet (what a session's presets can reach): its
  // build, if any, queues behind every prepare()d one. Returns at once.
  virtual void prefetch(const FrameSnapshot& /*snapshot*/, const RenderSettings& /*settings*/) {}
  // Called on a thread of the renderer's each time a background build finishes (a frame that
  // prepare() refused may be ready now). Set it before the first prepare().
  virtual void setOnBuilt(std::function<void()> /*onBuilt*/) {}
  // Background builds queued or running (prepare()d and prefetched ones).
  virtual std::size_t buildsPending() const { return 0; }
};

// The depth-tool numbers for a snapshot (shared by every implementation): the view user's own
// lens only (shown lenses do not enter), so a bird's-eye view, whose own lens is off, has none.
DepthToolNumbers depthToolFor(const FrameSnapshot& snapshot);

}  // namespace lensroom
