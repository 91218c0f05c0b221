#pragma once
// The GL raycaster: the Renderer interface on OpenGL 4.5 (headless EGL), rendering the same
// snapshots as the CPU reference and held against it in tests/gl.
//
// Per frame: datasets are uploaded as 3D textures once per volume (cache keyed by the volume's
// identity: volumes are immutable and shared); transfer functions become 1D tables once per
// content; brick masks (8^3 bricks, renderer/core/brick_grid.h) once per (volume, TF) pair. The
// shader (shaders/raycast.glsl) is compiled per variant: what the scene does not use is compiled
// out. Lenses, trace poses and sculpt poses go to an SSBO each frame (they are small).
//
// Threading: one GlRaycaster per GL context; all calls on the thread where that context is current.
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "renderer/core/brick_grid.h"
#include "renderer/core/renderer.h"
#include "renderer/gl/egl_context.h"
#include "renderer/gl/gl_objects.h"
#include "renderer/gl/readback.h"
#include "renderer/gl/sculpt_field.h"
#include "renderer/gl/shader_program.h"
#include "renderer/gl/variant_plan.h"
#include "renderer/gl/volume_texture.h"

namespace lensroom::gl {

// Switches for measurement (bench/raycast.cpp); the defaults are the fast, exact configuration.
struct GlOptions {
  // Shader variants a frame needs and this raycaster has not built are built on a thread of their
  // own (see GlRaycaster::prepare), so the thread that renders need not wait for a compile.
  bool backgroundBuilds = false;
  // With background builds: how long prepare() waits for the build of a frame it has just queued
  // before it says the frame is not ready (a variant in the driver's shader cache builds in tens
  // of milliseconds; a new one in seconds). 0: it never waits.
  double buildWaitMs = 0.0;
  bool brickSkipping = true;    // empty-space skipping over the brick masks
  bool segmentSkipping = true;  // hidden pieces cost nothing (off: marched and discarded)
  // Compute shader (8x8 groups, lanes as 4x2 pixel blocks) or fragment shader (the default): on
  // llvmpipe the fragment path is 20-30 % faster in wall time at 256x256 and 512x512, interleaved
  // runs in docs/gl-raycaster.md; identical images up to one 8-bit level.
  bool compute = false;
  // Debug output instead of the image: red = the bits of the regions each pixel's ray meets
  // (renderer/core/region_mask.h), for holding the shader's segmentation against segmentRay().
  // A frame with no dataset to sample renders no pass and gives the background.
  bool regionMask = false;
  // Gradient source of shaded regions (volume_texture.h): Central = six extra fetches per shaded
  // sample (the baseline); Texel8/Texel16 = one fetch of a precomputed gradient + scalar texel.
  ShadingTexel shading = ShadingTexel::Texel16;
};

// The exact maximum opacity of `tf` over data values [lo, hi]: > 0 where a brick may show.
double maxOpacityOver(const TransferFunction& tf, double lo, double hi);

class GlRaycaster final : public Renderer {
 public:
  // Uses the GL context current on the calling thread.
  explicit GlRaycaster(GlOptions options = {});
  // Creates and owns a headless EGL context (for tools and servers).
  static std::unique_ptr<GlRaycaster> createWithContext(GlOptions options = {});
  ~GlRaycaster() override;

  std::string name() const override { return "gl"; }
  // Synchronous: submit() then collect(). Needs no split frame pending (logic_error otherwise).
  RenderResult render(const FrameSnapshot& snapshot, const RenderSettings& settings) override;

  // Split rendering for a pipelined caller (a server rendering frame N+1 while it encodes frame
  // N): submit() validates the snapshot, uploads what changed, queues the ray pass and the copy of
  // its pixels into a pixel buffer object, and returns without waiting for the GPU; collect()
  // returns the oldest submitted frame, waiting only for that frame's copy. The images equal
  // render()'s. At most kMaxInFlight frames may be pending (submit() throws logic_error past it);
  // stats.ms of a collected frame is the time spent inside its submit() and collect() calls.
  // Bad input throws from submit() (std::invalid_argument) and leaves nothing pending.
  static constexpr int kMaxInFlight = 2;
  void submit(const FrameSnapshot& snapshot, const RenderSettings& settings);
  RenderResult collect();

  // With GlOptions::backgroundBuilds: true when this frame's shader variant and its uploads
  // (volume textures, shading texels, brick masks) are here (or the frame needs none, or cannot be
  // rendered: submit() says why); otherwise the frame is queued for the builder thread and false
  // is returned until the builder is done. Without background builds always true: submit() builds
  // what it needs itself. The builder renders the frame at 8x8 in an EGL context of its own in
  // this one's share group: that compiles every stage the driver compiles, including code
  // generated at the first draw (llvmpipe), and the program and uploads are handed over as they
  // are (docs/gl-raycaster.md, "Variants built in the background").
  bool prepare(const FrameSnapshot& snapshot, const RenderSettings& settings) override;
  // As prepare(), for a frame nobody waits for yet (a server compiling what its presets can
  // reach): queued behind every prepare()d build.
  void prefetch(const FrameSnapshot& snapshot, const RenderSettings& settings) override;
  // Called on the builder's thread each time it finishes a variant (a server wakes its render
  // thread with it). Set before the first prepare().
  void setOnBuilt(std::function<void()> onBuilt) override;
  // Variants queued or building on the builder thread.
  std::size_t buildsPending() const override;
  // Gives back every texture, table and program (the builder does when its builds stop coming).
  void releaseCaches();
  std::size_t pending() const { return pending_.size(); }

  GlOptions& options() { return options_; }
  // "llvmpipe (LLVM 15.0.6, 256 bits)" and the like.
  std::string glRenderer() const;
  // Shader programs built (compiled and linked) so far, and the wall time spent building them.
  // A driver that generates code at the first draw (llvmpipe) spends more in that frame.
  struct CompileStats {
    int programs = 0;
    double ms = 0.0;
    // The first frame drawn with each program new to this raycaster, submit to collect: where a
    // driver's code generation at the first draw shows (llvmpipe: seconds, unless its shader
    // cache has the variant).
    double firstDrawMs = 0.0;
    // Volume textures, shading texels and brick masks this raycaster made itself (with a builder,
    // only frames that were not prepare()d make any).
    int uploads = 0;
  };
  const CompileStats& compileStats() const { return compileStats_; }
  // compileStats() with the builder thread's added (what this raycaster cost in compiles in all).
  CompileStats buildStats() const;
  // The shader variant a frame is drawn with, planned as submit() plans it but nothing uploaded
  // or drawn (its key is "" when the frame needs no ray pass). Measurements name variants by it.
  struct Variant {
    VariantPlan plan;
    std::string key;
  };
  Variant variantOf(const FrameSnapshot& snapshot, const RenderSettings& settings);

 private:
  // What a volume needs on the GPU and beside it. Shared with the builder's raycaster, which makes
  // them off the render thread and hands them over (adoptUploads()); the textures are objects of
  // the share group, deleted by whichever raycaster lets go of them last, on its own thread.
  struct VolumeEntry {
    std::weak_ptr<const Volume> volume;
    std::shared_ptr<const VolumeTexture> texture;
    std::shared_ptr<const VolumeTexture> shadingTexture;  // built on first use by a shaded region
    ShadingTexel shadingKind = ShadingTexel::Central;
    std::shared_ptr<const BrickGrid> bricks;
    // Brick masks keyed by TF content.
    std::map<std::string, std::shared_ptr<const std::vector<std::uint8_t>>> masks;
    std::uint64_t lastUse = 0;
  };
  struct TfEntry {
    TransferFunction tf;
    std::string key;  // the TF's content (its identity for the cache)
    Texture texture;
    float domainLo = 0.0f, domainHi = 1.0f;
    std::uint64_t lastUse = 0;
  };

  VolumeEntry& volumeEntry(const std::shared_ptr<const Volume>& v);
  // The entry of `v` if there is one (nothing is uploaded).
  VolumeEntry* findVolumeEntry(const std::shared_ptr<const Volume>& v);
  // Takes what the builders uploaded and this raycaster lacks.
  void adoptUploads();
  // Takes from `made` (another raycaster's entries) what this one lacks: textures, a shading
  // texel of this raycaster's kind, brick masks.
  void mergeUploads(std::map<const Volume*, VolumeEntry> made);
  TfEntry& tfEntry(const TransferFunction& tf);
  const std::vector<std::uint8_t>& brickMask(VolumeEntry& e, const TransferFunction& tf);
  bool hasBrickMask(const VolumeEntry& e, const TransferFunction& tf) const;
  const VolumeTexture& shadingTexture(VolumeEntry& e);
  ShaderProgram& program(const std::string& key, const VariantPlan& plan);
  // submit() up to the choice of variant; with `planOnly` it stops there, uploads nothing and
  // returns the variant's key ("" when the frame needs no pass), with `uploadsReady` false when a
  // texture, shading texel or brick mask the frame needs is not here yet; else it queues the frame
  // and returns "".
  // A frame's slots, variant and solids (planGl()), then its uniforms (setUniforms()).
  struct GlFrame;
  GlFrame planGl(const FrameSnapshot& snapshot, const RenderSettings& settings, bool planOnly);
  void setUniforms(const GlFrame& f, GLuint program, const RenderSettings& settings);
  std::string submitOrPlan(const FrameSnapshot& snapshot, const RenderSettings& settings,
                           bool planOnly, bool* uploadsReady = nullptr);
  bool requestBuild(const FrameSnapshot& snapshot, const RenderSettings& settings, bool urgent);
  void evict();

  GlOptions options_;
  std::unique_ptr<EglContext> ownedContext_;
  class Builder;
  // What the two builders share: one mutex over both, and the volumes' uploads they made that
  // this raycaster has not taken yet (each build starts from these).
  struct BuildShared {
    std::mutex mutex;
    std::condition_variable changed;
    std::map<const Volume*, VolumeEntry> made;
  };
  std::shared_ptr<BuildShared> buildShared_;
  // The frames views wait for, and the guesses (prefetch()), each on a thread of its own.
  std::unique_ptr<Builder> builder_, prefetcher_;
  static constexpr int kSpeculativeNiceness = 10;
  void startBuilders();
  std::map<const Volume*, VolumeEntry> volumes_;
  std::vector<TfEntry> tfs_;
  std::map<std::string, ShaderProgram> programs_;
  Texture target_;
  Framebuffer fbo_;
  VertexArray vao_;
  Buffer solids_;
  Buffer counters_;
  Buffer bricks_;
  Buffer solidTiles_;  // screen tiles -> solids (solid_tiles.h)
  // Frames submitted and not yet collected, oldest first. A frame with no GL pass (nothing
  // visible) carries its image and skips the readback ring.
  struct Pending {
    RenderResult result;
    double submitMs = 0.0;
    double submitCpuMs = 0.0;  // the calling thread's CPU time in submit()
    std::size_t variant = 0;   // std::hash of the variant's key (logs name it by that)
    int uploads = 0;           // textures, shading texels and brick masks submit() made
    bool readback = false;
    std::size_t counterSlot = 0;
    bool newProgram = false;  // the first frame drawn with its program
  };
  std::deque<Pending> pending_;
  Buffer sampleCounts_[kMaxInFlight];  // each pending frame's copy of the sample counter
  std::size_t nextCounter_ = 0;
  AsyncReadback readback_{kMaxInFlight};
  SculptField sculptField_;
  int targetW_ = 0, targetH_ = 0;
  std::uint64_t frame_ = 0;
  std::uint64_t evictions_ = 0;  // volume entries given back so far (names the builder's jobs)
  CompileStats compileStats_;
};

}  // namespace lensroom::gl
