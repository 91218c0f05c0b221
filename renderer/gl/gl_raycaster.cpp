#include "renderer/gl/gl_raycaster.h"
#include "renderer/gl/solid_tiles.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <deque>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <thread>
#include <utility>

#include <fmt/core.h>

#include "renderer/core/frame_plan.h"
#include "renderer/gl/readback.h"

namespace lensroom::gl {
namespace {

constexpr int kTfTableSize = 4096;  // piecewise TFs: entries over the span of their points
constexpr int kMaxLabelTable = 65536;
constexpr int kMaxHitsCap = 64;  // raw sculpt hits one ray keeps in the parity baseline

// Texture units: datasets 0-3, transfer functions 4-7, the sculpt field 8.
constexpr int kUnitVolume = 0, kUnitTf = 4, kUnitField = 8;
// A first draw with a program the builder drew before that takes longer than this was generated
// again on the render thread (logged).
constexpr double kSlowFirstDrawMs = 1000.0;

// CPU time of the calling thread: llvmpipe generates a shader's code on the thread that draws
// with it, and rasterises on threads of its own, so a slow draw with much of it here is codegen.
double threadCpuMs() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

// Where the fragment path draws a W x H image in its framebuffer. llvmpipe bins a draw into
// 64x64 screen tiles, each rasterised by one thread: an image of one tile (the server's 64x64
// interactive frames) would run on one core. Placed across a tile corner it spans four tiles
// of equal size, and every rasteriser thread gets a share. Images of four tiles or more stay at
// the corner of the framebuffer.
glm::ivec2 binOrigin(int W, int H) {
  constexpr int kBin = 64;
  const int bins = ((W + kBin - 1) / kBin) * ((H + kBin - 1) / kBin);
  if (bins >= 4) return {0, 0};
  return {W <= kBin ? kBin - W / 2 : 0, H <= kBin ? kBin - H / 2 : 0};
}

// "name[i]" (fmt: GCC 12 warns falsely on chained std::string operator+ here).
std::string indexed(const char* name, int i) {
  return fmt::format("{}[{}]", name, i);
}

glm::mat4 toFloat(const glm::dmat4& m) {
  return glm::mat4(m);
}

int shapeCode(SolidShape s) {
  switch (s) {
    case SolidShape::Box:
      return 0;
    case SolidShape::Cylinder:
      return 1;
    case SolidShape::Sphere:
      return 2;
  }
  return 0;
}

struct SolidGpu {
  glm::mat4 unitFromWorld;
  glm::ivec4 shapeRegion;
};
static_assert(sizeof(SolidGpu) == 80);

std::string tfKey(const TransferFunction& tf) {
  std::string k = tf.kind == TransferFunction::Kind::Labels ? "L" : "P";
  for (const auto& c : tf.colour)
    k += fmt::format("c{},{},{},{};", c.value, c.rgb.r, c.rgb.g, c.rgb.b);
  for (const auto& o : tf.opacity) k += fmt::format("o{},{};", o.value, o.alpha);
  for (const auto& [id, c] : tf.labels)
    k += fmt::format("l{}:{},{},{},{};", id, c.r, c.g, c.b, c.a);
  k += fmt::format("x{},{},{},{}", tf.otherLabel.r, tf.otherLabel.g, tf.otherLabel.b,
                   tf.otherLabel.a);
  return k;
}

}  // namespace

double maxOpacityOver(const TransferFunction& tf, double lo, double hi) {
  if (!(lo <= hi)) return 0.0;
  if (tf.kind == TransferFunction::Kind::Labels) {
    // Nearest sampling reads voxel values, rounded to ids as evaluate() does.
    const auto idLo = static_cast<std::int64_t>(std::llround(lo));
    const auto idHi = static_cast<std::int64_t>(std::llround(hi));
    double m = 0.0;
    std::int64_t inTable = 0;
    for (auto it = tf.labels.lower_bound(idLo); it != tf.labels.end() && it->first <= idHi; ++it) {
      m = std::max(m, it->second.a);
      ++inTable;
    }
    if (inTable < idHi - idLo + 1) m = std::max(m, tf.otherLabel.a);
    return m;
  }
  // Piecewise linear: the maximum lies at an end of [lo, hi] or at a point inside it.
  double m = std::max(tf.evaluate(lo).a, tf.evaluate(hi).a);
  for (const auto& p : tf.opacity) {
    if (p.value > lo && p.value < hi) m = std::max(m, p.alpha);
  }
  return m;
}

GlRaycaster::GlRaycaster(GlOptions options) : options_(options) {
  fbo_ = makeFramebuffer();
  vao_ = makeVertexArray();
  solids_ = makeBuffer();
  counters_ = makeBuffer();
  bricks_ = makeBuffer();
  solidTiles_ = makeBuffer();
  glNamedBufferData(counters_.id(), 16, nullptr, GL_DYNAMIC_READ);
  for (Buffer& b : sampleCounts_) {
    b = makeBuffer();
    glNamedBufferData(b.id(), 16, nullptr, GL_STREAM_READ);
  }
}

std::unique_ptr<GlRaycaster> GlRaycaster::createWithContext(GlOptions options) {
  auto ctx = EglContext::create();
  auto r = std::make_unique<GlRaycaster>(options);
  r->ownedContext_ = std::move(ctx);
  return r;
}

GlRaycaster::~GlRaycaster() {
  prefetcher_.reset();  // their threads and contexts first
  builder_.reset();
  if (buildShared_) buildShared_->made.clear();
  // GL objects must go before the context that owns them.
  programs_.clear();
  volumes_.clear();
  tfs_.clear();
  target_.reset();
  fbo_.reset();
  vao_.reset();
  solids_.reset();
  counters_.reset();
  pending_.clear();
  for (Buffer& b : sampleCounts_) b.reset();
  bricks_.reset();
  solidTiles_.reset();
}

std::string GlRaycaster::glRenderer() const {
  const auto* s = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  return s != nullptr ? s : "?";
}

GlRaycaster::VolumeEntry* GlRaycaster::findVolumeEntry(const std::shared_ptr<const Volume>& v) {
  auto it = volumes_.find(v.get());
  if (it == volumes_.end() || it->second.volume.lock() != v) return nullptr;
  return &it->second;
}

GlRaycaster::VolumeEntry& GlRaycaster::volumeEntry(const std::shared_ptr<const Volume>& v) {
  if (VolumeEntry* e = findVolumeEntry(v)) {
    e->lastUse = frame_;
    return *e;
  }
  // New volume (or a new one at a recycled address): upload once.
  VolumeEntry e;
  e.volume = v;
  e.texture = std::make_shared<const VolumeTexture>(*v);
  ++compileStats_.uploads;
  e.lastUse = frame_;
  auto& slot = volumes_[v.get()];
  slot = std::move(e);
  return slot;
}

GlRaycaster::TfEntry& GlRaycaster::tfEntry(const TransferFunction& tf) {
  const std::string key = tfKey(tf);
  for (TfEntry& e : tfs_) {
    if (e.key == key) {
      e.lastUse = frame_;
      return e;
    }
  }
  TfEntry e;
  e.tf = tf;
  e.key = key;
  e.lastUse = frame_;
  std::vector<glm::vec4> table;
  if (tf.kind == TransferFunction::Kind::Labels) {
    std::int64_t lo = 0, hi = 0;
    if (!tf.labels.empty()) {
      lo = tf.labels.begin()->first;
      hi = std::min(tf.labels.rbegin()->first, lo + kMaxLabelTable - 1);
    }
    for (std::int64_t id = lo; id <= hi; ++id) {
      auto it = tf.labels.find(id);
      table.push_back(glm::vec4(it != tf.labels.end() ? it->second : tf.otherLabel));
    }
    e.domainLo = static_cast<float>(lo);
    e.domainHi = static_cast<float>(hi);
  } else {
    double lo = kInf, hi = -kInf;
    for (const auto& c : tf.colour) lo = std::min(lo, c.value), hi = std::max(hi, c.value);
    for (const auto& o : tf.opacity) lo = std::min(lo, o.value), hi = std::max(hi, o.value);
    if (!std::isfinite(lo)) lo = 0.0, hi = 1.0;
    if (!(hi > lo)) hi = lo + 1.0;
    for (int i = 0; i < kTfTableSize; ++i) {
      const double v = lo + (hi - lo) * i / (kTfTableSize - 1);
      glm::dvec4 c = tf.evaluate(v);
      c.a = std::clamp(c.a, 0.0, 1.0);
      table.push_back(glm::vec4(c));
    }
    e.domainLo = static_cast<float>(lo);
    e.domainHi = static_cast<float>(hi);
  }
  e.texture = makeTexture(GL_TEXTURE_1D);
  const GLuint t = e.texture.id();
  glTextureStorage1D(t, 1, GL_RGBA32F, static_cast<GLsizei>(table.size()));
  glTextureSubImage1D(t, 0, 0, static_cast<GLsizei>(table.size()), GL_RGBA, GL_FLOAT, table.data());
  const GLint filter = tf.kind == TransferFunction::Kind::Labels ? GL_NEAREST : GL_LINEAR;
  glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, filter);
  glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, filter);
  glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  tfs_.push_back(std::move(e));
  return tfs_.back();
}

const std::vector<std::uint8_t>& GlRaycaster::brickMask(VolumeEntry& e,
                                                        const TransferFunction& tf) {
  const std::string key = tfKey(tf);
  auto it = e.masks.find(key);
  if (it != e.masks.end()) return *it->second;
  const auto vol = e.volume.lock();
  if (!e.bricks) e.bricks = std::make_shared<const BrickGrid>(*vol);
  ++compileStats_.uploads;
  auto mask = std::make_shared<const std::vector<std::uint8_t>>(
      e.bricks->classify([&](float lo, float hi) { return maxOpacityOver(tf, lo, hi) > 0.0; }));
  return *(e.masks[key] = std::move(mask));
}

bool GlRaycaster::hasBrickMask(const VolumeEntry& e, const TransferFunction& tf) const {
  return e.bricks && e.masks.count(tfKey(tf)) > 0;
}

const VolumeTexture& GlRaycaster::shadingTexture(VolumeEntry& e) {
  if (!e.shadingTexture || e.shadingKind != options_.shading) {
    e.shadingTexture = std::make_shared<const VolumeTexture>(*e.volume.lock(), options_.shading);
    ++compileStats_.uploads;
    e.shadingKind = options_.shading;
  }
  return *e.shadingTexture;
}

void GlRaycaster::evict() {
  // Volumes no longer alive, or unused for many frames, give their GPU memory back.
  for (auto it = volumes_.begin(); it != volumes_.end();) {
    if (it->second.volume.expired() || frame_ - it->second.lastUse > 64) {
      it = volumes_.erase(it);
      ++evictions_;
    } else {
      ++it;
    }
  }
  tfs_.erase(std::remove_if(tfs_.begin(), tfs_.end(),
                            [&](const TfEntry& e) { return frame_ - e.lastUse > 64; }),
             tfs_.end());
}

RenderResult GlRaycaster::render(const FrameSnapshot& snapshot, const RenderSettings& settings) {
  if (!pending_.empty())
    throw std::logic_error("GlRaycaster::render() with split frames pending: collect() them first");
  submit(snapshot, settings);
  return collect();
}

RenderResult GlRaycaster::collect() {
  if (pending_.empty()) throw std::logic_error("GlRaycaster::collect() with no frame submitted");
  const auto start = std::chrono::steady_clock::now();
  const double cpuStart = threadCpuMs();
  Pending f = std::move(pending_.front());
  pending_.pop_front();
  RenderResult result = std::move(f.result);
  if (f.readback) {
    result.image = *readback_.finish();
    GLuint count = 0;
    glGetNamedBufferSubData(sampleCounts_[f.counterSlot].id(), 0, sizeof(count), &count);
    result.stats.samples = count;
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR)
      throw std::runtime_error(fmt::format("GL raycaster: GL error 0x{:x}", err));
  }
  result.stats.ms =
      f.submitMs +
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (f.newProgram) {
    compileStats_.firstDrawMs += result.stats.ms;
    if (builder_ && result.stats.ms > kSlowFirstDrawMs) {
      // The builder drew this variant first, so the driver should have found its code in its
      // shader cache; it generated it again here, while every other view waited (if this
      // thread's CPU time says so; otherwise the draw waited for the cores or a lock).
      std::fprintf(stderr,
                   "lensroom: GL raycaster: the first draw of a variant built in the background "
                   "took %.0f ms on the render thread (%.0f ms of its CPU, %d uploads made there); "
                   "variant %zx\n",
                   result.stats.ms, f.submitCpuMs + threadCpuMs() - cpuStart, f.uploads, f.variant);
    }
  }
  return result;
}

void GlRaycaster::submit(const FrameSnapshot& snapshot, const RenderSettings& settings) {
  (void)submitOrPlan(snapshot, settings, false);
}

// The GL side of one frame, planned before anything is drawn: the frame plan, where the frame's
// datasets and TFs sit (slots), which regions the shader marches, the variant and the solids.
struct GlRaycaster::GlFrame {
  FramePlan fp;
  struct DsSlot {
    std::string id;
    std::shared_ptr<const Volume> volume;
    glm::dmat4 worldFromVoxel;
    VolumeEntry* entry;  // nullptr in planOnly when the volume is not uploaded
  };
  std::vector<DsSlot> ds;
  std::vector<std::size_t> tfSlots;  // indices into tfs_ (stable until evict() at the end)
  int regionDs[kMaxRegions] = {}, regionTf[kMaxRegions] = {};
  bool present[kMaxRegions] = {};
  bool marched[kMaxRegions] = {};  // regions whose datasets the shader reads
  bool bricksRegion[kMaxRegions] = {};
  bool slotGradient[4] = {};
  bool anyBricks = false;
  const Dataset* contextDs = nullptr;
  VariantPlan variant;
  std::string key;
  std::vector<SolidGpu> solids;
  std::vector<Solid> solidList;  // the same, for binning into screen tiles
  bool uploaded = true;          // every dataset slot has its volume entry
};

GlRaycaster::GlFrame GlRaycaster::planGl(const FrameSnapshot& snapshot,
                                         const RenderSettings& settings, bool planOnly) {
  GlFrame f;
  f.fp = planFrame(snapshot, settings);
  const FramePlan& fp = f.fp;
  const Scene& scene = *fp.scene;
  if (!planOnly) ++frame_;
  const TimeUs now = fp.timeUs;
  const RegionGeometry& geom = fp.geometry;
  const RegionSet& regions = fp.regions;
  const std::vector<ShownLens>& shown = fp.shown;
  if (shown.size() > static_cast<std::size_t>(kMaxShownLenses)) {
    throw std::invalid_argument(
        fmt::format("GL raycaster: {} other users' lenses in one frame, at most {}", shown.size(),
                    kMaxShownLenses));
  }
  // Regions 0-3 are the user's own (context .. focus), 4.. the shown lenses with their owners'
  // focus.
  const int nRegions = static_cast<int>(fp.region.size());
  auto assignmentOf = [&](int r) -> const Assignment& {
    return fp.region[static_cast<std::size_t>(r)].assignment;
  };

  auto& present = f.present;
  present[0] = true;
  present[1] = !geom.trace.empty();
  present[2] = !geom.sculpt.empty();
  present[3] = geom.focus.has_value();
  for (int r = 4; r < nRegions; ++r) present[r] = true;

  // Datasets and TFs the frame samples, in slots.
  auto& ds = f.ds;
  auto& tfSlots = f.tfSlots;
  auto& regionDs = f.regionDs;
  auto& regionTf = f.regionTf;
  bool active[kMaxRegions] = {};
  auto& marched = f.marched;
  bool& ready = f.uploaded;
  for (int r = 0; r < nRegions; ++r) {
    const Assignment& a = assignmentOf(r);
    active[r] = present[r] && a.mode != Mode::Hidden;
    // With segment skipping off, hidden pieces are marched too (a measurement baseline).
    marched[r] = active[r] || (present[r] && !options_.segmentSkipping &&
                               scene.findDataset(a.dataset) != nullptr &&
                               scene.findTransferFunction(a.transferFunction) != nullptr);
    if (!marched[r]) continue;
    const Dataset* d = scene.findDataset(a.dataset);
    const TransferFunction* tf = scene.findTransferFunction(a.transferFunction);
    int slot = -1;
    for (std::size_t i = 0; i < ds.size(); ++i) {
      if (ds[i].id == d->id) slot = static_cast<int>(i);
    }
    if (slot < 0) {
      if (ds.size() == 4)
        throw std::invalid_argument("GL raycaster: more than 4 datasets in one frame");
      const auto& vol = d->frames[static_cast<std::size_t>(d->frameIndexAt(now))];
      VolumeEntry* entry = planOnly ? findVolumeEntry(vol) : &volumeEntry(vol);
      ready &= entry != nullptr;
      ds.push_back({d->id, vol, d->worldFromVoxel(now), entry});
      slot = static_cast<int>(ds.size()) - 1;
    }
    regionDs[r] = slot;
    const auto te = static_cast<std::size_t>(&tfEntry(*tf) - tfs_.data());
    int tslot = -1;
    for (std::size_t i = 0; i < tfSlots.size(); ++i) {
      if (tfSlots[i] == te) tslot = static_cast<int>(i);
    }
    if (tslot < 0) {
      if (tfSlots.size() == 4) {
        throw std::invalid_argument("GL raycaster: more than 4 transfer functions in one frame");
      }
      tfSlots.push_back(te);
      tslot = static_cast<int>(tfSlots.size()) - 1;
    }
    regionTf[r] = tslot;
  }
  auto slotTf = [&](int slot) -> const TfEntry& {
    return tfs_[tfSlots[static_cast<std::size_t>(slot)]];
  };
  if (ds.empty()) return f;

  // Per-region variant choices (variant_plan.h).
  VariantPlan& plan = f.variant;
  bool anyShading = false;
  bool& anyBricks = f.anyBricks;
  bool shadeRegion[kMaxRegions] = {};
  auto& bricksRegion = f.bricksRegion;
  auto& slotGradient = f.slotGradient;
  for (int r = 0; r < nRegions; ++r) {
    if (!marched[r]) continue;
    const Assignment& a = assignmentOf(r);
    const bool labels = slotTf(regionTf[r]).tf.kind == TransferFunction::Kind::Labels;
    const bool volumeLike =
        a.mode == Mode::Volume || a.mode == Mode::Subvolume || a.mode == Mode::Hidden;
    shadeRegion[r] = settings.shading && a.shading && !labels && volumeLike;
    bricksRegion[r] = options_.brickSkipping && volumeLike;
    anyShading |= shadeRegion[r];
    anyBricks |= bricksRegion[r];
    if (shadeRegion[r] && options_.shading != ShadingTexel::Central)
      slotGradient[regionDs[r]] = true;
    plan.regions.push_back({.region = r,
                            .datasetSlot = regionDs[r],
                            .tfSlot = regionTf[r],
                            .mode = active[r] ? a.mode : Mode::Hidden,
                            .shade = shadeRegion[r],
                            .labels = labels,
                            .chroma = a.mode == Mode::Subvolume && a.chromadepth,
                            .sliceTf = a.sliceUsesTf || labels,
                            .bricks = bricksRegion[r]});
  }
  for (std::size_t i = 0; i < ds.size(); ++i) plan.gradientSlot[i] = slotGradient[i];

  auto& solids = f.solids;
  auto& solidList = f.solidList;
  auto addSolid = [&](const Solid& s, int region) {
    solids.push_back({toFloat(unitFromWorld(s)), glm::ivec4(shapeCode(s.shape), region, 0, 0)});
    solidList.push_back(s);
  };
  if (geom.focus) addSolid(*geom.focus, static_cast<int>(Region::Focus));
  for (std::size_t k = 0; k < shown.size(); ++k) addSolid(shown[k].solid, 4 + static_cast<int>(k));
  // The field method reads the sculpt union from the carved field, not from the solids.
  const Dataset* contextDs = f.contextDs = scene.findDataset(regions[Region::Context].dataset);
  const bool sculptField =
      present[2] && geom.sculptMethod == SculptMethod::Field && contextDs != nullptr;
  if (!sculptField) {
    for (const Solid& s : geom.sculpt) addSolid(s, static_cast<int>(Region::Sculpt));
  }
  for (const Solid& s : geom.trace) addSolid(s, static_cast<int>(Region::Trace));
  // The parity baseline keeps raw sculpt hits (capped); the exact unions need no per-solid slot.
  // Other methods keep MAX_HITS at 1, so that their variant does not change with the count.
  int maxHits = 1;
  while (geom.sculptMethod == SculptMethod::ParityFloat &&
         maxHits < static_cast<int>(geom.sculpt.size()) && maxHits < kMaxHitsCap) {
    maxHits *= 2;
  }

  const int numLights = std::clamp(static_cast<int>(scene.lighting.lights.size()), 1, kMaxLights);
  plan.numDatasets = static_cast<int>(ds.size());
  plan.numTfs = static_cast<int>(tfSlots.size());
  plan.numLights = numLights;
  plan.numShown = static_cast<int>(shown.size());
  plan.maxHits = maxHits;
  plan.compute = options_.compute;
  plan.focus = present[3];
  plan.trace = present[1];
  plan.sculpt = present[2];
  plan.sculptParity = present[2] && geom.sculptMethod == SculptMethod::ParityFloat;
  plan.sculptField = sculptField;
  plan.clip = regions.contextClip && marched[0];
  plan.shading = anyShading;
  const double sh = scene.lighting.shininess;
  if (sh >= 0.0 && sh <= 256.0 && sh == std::floor(sh)) plan.shininessInt = static_cast<int>(sh);
  plan.regionMask = options_.regionMask;
  f.key = variantKey(plan);
  return f;
}

GlRaycaster::Variant GlRaycaster::variantOf(const FrameSnapshot& snapshot,
                                            const RenderSettings& settings) {
  GlFrame f = planGl(snapshot, settings, true);
  if (f.ds.empty()) return {};
  return {std::move(f.variant), std::move(f.key)};
}

void GlRaycaster::setUniforms(const GlFrame& f, GLuint p, const RenderSettings& settings) {
  const FramePlan& fp = f.fp;
  const Scene& scene = *fp.scene;
  const User* user = fp.user;
  const TimeUs now = fp.timeUs;
  const RegionGeometry& geom = fp.geometry;
  const RegionSet& regions = fp.regions;
  const std::vector<ShownLens>& shown = fp.shown;
  const int nRegions = static_cast<int>(fp.region.size());
  auto assignmentOf = [&](int r) -> const Assignment& {
    return fp.region[static_cast<std::size_t>(r)].assignment;
  };
  const int W = fp.width, H = fp.height;
  const auto& ds = f.ds;
  const auto& tfSlots = f.tfSlots;
  const auto& regionDs = f.regionDs;
  const auto& regionTf = f.regionTf;
  const auto& present = f.present;
  const auto& marched = f.marched;
  const auto& bricksRegion = f.bricksRegion;
  const auto& slotGradient = f.slotGradient;
  const auto& solids = f.solids;
  const auto& solidList = f.solidList;
  const bool anyBricks = f.anyBricks, anyShading = f.variant.shading;
  const bool sculptField = f.variant.sculptField;
  const Dataset* contextDs = f.contextDs;
  const int numLights = f.variant.numLights;
  const glm::dvec3 bg = scene.background;
  auto slotTf = [&](int slot) -> const TfEntry& {
    return tfs_[tfSlots[static_cast<std::size_t>(slot)]];
  };
  auto loc = [&](const std::string& n) { return glGetUniformLocation(p, n.c_str()); };
  auto set1i = [&](const std::string& n, int v) { glProgramUniform1i(p, loc(n), v); };
  auto set1f = [&](const std::string& n, double v) {
    glProgramUniform1f(p, loc(n), static_cast<float>(v));
  };
  auto set3f = [&](const std::string& n, const glm::dvec3& v) {
    glProgramUniform3f(p, loc(n), static_cast<float>(v.x), static_cast<float>(v.y),
                       static_cast<float>(v.z));
  };

  // Camera (camera.h pixelRay()).
  const Camera& cam = user->camera;
  const glm::dmat4 wv = cam.worldFromView();
  const glm::dvec3 right(wv[0]), up(wv[1]), eye(wv[3]);
  const double aspect = static_cast<double>(W) / H;
  glProgramUniform2i(p, loc("uSize"), W, H);
  const glm::ivec2 origin = options_.compute ? glm::ivec2(0) : binOrigin(W, H);
  glProgramUniform2i(p, loc("uOrigin"), origin.x, origin.y);
  glProgramUniform2i(p, loc("uDispatchRows"), H - f.fp.rowEnd, H - f.fp.rowBegin);
  if (cam.projection == Projection::Perspective) {
    const double th = std::tan(glm::radians(cam.fovYDegrees) * 0.5);
    set1i("uOrtho", 0);
    set3f("uEye", cam.eye);
    set3f("uRight", right * (th * aspect));
    set3f("uUp", up * th);
    set3f("uForward", -glm::dvec3(wv[2]));
  } else {
    const double hh = cam.orthoHeightMm * 0.5;
    set1i("uOrtho", 1);
    set3f("uEye", eye);
    set3f("uRight", right * (hh * aspect));
    set3f("uUp", up * hh);
    set3f("uForward", cam.forward());
  }
  set3f("uBackground", bg);
  set1f("uStepMm", settings.step * scene.finestSpacingMm());
  set1f("uEarly", settings.earlyTermination);
  set1f("uOpacityRef", scene.opacityReferenceMm);

  for (std::size_t i = 0; i < ds.size(); ++i) {
    const auto idx = static_cast<int>(i);
    const glm::dmat4 voxelFromWorld = glm::inverse(ds[i].worldFromVoxel);
    const VolumeTexture& tex =
        slotGradient[i] ? shadingTexture(*ds[i].entry) : *ds[i].entry->texture;
    glBindTextureUnit(static_cast<GLuint>(kUnitVolume + static_cast<int>(i)), tex.id());
    set1i(indexed("uVol", idx), kUnitVolume + static_cast<int>(i));
    const glm::mat4 m = toFloat(voxelFromWorld);
    glProgramUniformMatrix4fv(p, loc(indexed("uVoxelFromWorld", idx)), 1, GL_FALSE, &m[0][0]);
    set3f(indexed("uDims", idx), glm::dvec3(tex.dims()));
    glProgramUniform2f(p, loc(indexed("uEncoding", idx)), tex.encoding().offset,
                       tex.encoding().scale);
    glProgramUniform2f(p, loc(indexed("uGradEncoding", idx)), tex.gradientEncoding().offset,
                       tex.gradientEncoding().scale);
    glProgramUniform1f(p, loc(indexed("uGradZero", idx)), tex.gradientEncoding().zero);
    const glm::mat3 g(glm::transpose(glm::inverse(glm::dmat3(ds[i].worldFromVoxel))));
    glProgramUniformMatrix3fv(p, loc(indexed("uGradWorldFromVoxel", idx)), 1, GL_FALSE, &g[0][0]);
  }
  for (std::size_t i = 0; i < tfSlots.size(); ++i) {
    const auto idx = static_cast<int>(i);
    const TfEntry& te = slotTf(static_cast<int>(i));
    glBindTextureUnit(static_cast<GLuint>(kUnitTf + static_cast<int>(i)), te.texture.id());
    set1i(indexed("uTf", idx), kUnitTf + static_cast<int>(i));
    glProgramUniform2f(p, loc(indexed("uTfDomain", idx)), te.domainLo, te.domainHi);
    {
      // Piecewise lookup: u = clamp((v - lo) / span, 0, 1) at texel coordinate (u (n-1) + 0.5) / n,
      // folded into clamp(v * x + y, z, w).
      const double n = kTfTableSize, lo = te.domainLo,
                   span = static_cast<double>(te.domainHi) - te.domainLo;
      const double x = (n - 1.0) / (n * span), y = 0.5 / n - lo * x;
      glProgramUniform4f(p, loc(indexed("uTfMap", idx)), static_cast<float>(x),
                         static_cast<float>(y), static_cast<float>(0.5 / n),
                         static_cast<float>((n - 0.5) / n));
    }
    const glm::vec4 o(te.tf.otherLabel);
    glProgramUniform4f(p, loc(indexed("uTfOther", idx)), o.r, o.g, o.b, o.a);
  }

  // Region assignments and their frames.
  std::vector<std::uint8_t> brickBytes;
  const Solid& lens = user->lens.solid;
  for (int r = 0; r < nRegions; ++r) {
    const Assignment& a = assignmentOf(r);
    const auto idx = static_cast<int>(r);
    const glm::dvec4 plane = fp.region[static_cast<std::size_t>(r)].frame.plane();
    glProgramUniform4f(p, loc(indexed("uDepthPlane", idx)), static_cast<float>(plane.x),
                       static_cast<float>(plane.y), static_cast<float>(plane.z),
                       static_cast<float>(plane.w));
    glProgramUniform3f(p, loc(indexed("uSliceParams", idx)), static_cast<float>(a.sliceDepth),
                       static_cast<float>(std::min(a.subvolumeFront, a.subvolumeBack)),
                       static_cast<float>(std::max(a.subvolumeFront, a.subvolumeBack)));
    glProgramUniform2f(p, loc(indexed("uWindowLevel", idx)),
                       static_cast<float>(a.windowLevel.window),
                       static_cast<float>(a.windowLevel.level));
    if (marched[r] && bricksRegion[r]) {
      const auto& mask =
          brickMask(*ds[static_cast<std::size_t>(regionDs[r])].entry, slotTf(regionTf[r]).tf);
      const glm::ivec3 n = ds[static_cast<std::size_t>(regionDs[r])].entry->bricks->bricks();
      glProgramUniform4i(p, loc(indexed("uBrickInfo", idx)), n.x, n.y, n.z,
                         static_cast<int>(brickBytes.size()));
      brickBytes.insert(brickBytes.end(), mask.begin(), mask.end());
    }
  }
  if (anyBricks) {
    brickBytes.resize((brickBytes.size() + 3) / 4 * 4 + 4, 0);
    glNamedBufferData(bricks_.id(), static_cast<GLsizeiptr>(brickBytes.size()), brickBytes.data(),
                      GL_STREAM_DRAW);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, bricks_.id());
  }

  if (!solids.empty()) {
    glNamedBufferData(solids_.id(), static_cast<GLsizeiptr>(solids.size() * sizeof(SolidGpu)),
                      solids.data(), GL_STREAM_DRAW);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, solids_.id());
    set1f("uSculptC", geom.sculpt.empty()
                          ? 0.0
                          : static_cast<double>(1.0f / static_cast<float>(geom.sculpt.size())));
  }
  if (present[1] || present[2] || present[3] || !shown.empty()) {
    // Each pixel intersects only the solids binned to its tile (solid_tiles.h).
    const SolidTiles tiles = binSolids(solidList, user->camera, W, H);
    glNamedBufferData(solidTiles_.id(),
                      static_cast<GLsizeiptr>(tiles.data.size() * sizeof(std::uint32_t)),
                      tiles.data.data(), GL_STREAM_DRAW);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 4, solidTiles_.id());
    glProgramUniform2i(p, loc("uTiles"), tiles.tileSize, tiles.tilesX);
  }
  if (sculptField) {
    sculptField_.update(geom.sculpt, contextDs->frameAt(now), contextDs->worldFromVoxel(now));
    glBindTextureUnit(kUnitField, sculptField_.texture());
    set1i("uField", kUnitField);
    const glm::mat4 m = toFloat(sculptField_.textureFromWorld());
    glProgramUniformMatrix4fv(p, loc("uFieldFromWorld"), 1, GL_FALSE, &m[0][0]);
    set3f("uFieldBoxLo", glm::dvec3(0.0));
    set3f("uFieldBoxHi", glm::dvec3(1.0));
    set1f("uFieldMarginMm", sculptField_.marginMm());
    set1f("uFieldMinStepMm", sculptField_.minStepMm());
  }
  if (regions.contextClip && marched[0]) {
    const glm::mat4 m = toFloat(unitFromWorld(*regions.contextClip));
    glProgramUniformMatrix4fv(p, loc("uClipUnitFromWorld"), 1, GL_FALSE, &m[0][0]);
    set1i("uClipShape", shapeCode(regions.contextClip->shape));
  }
  if (present[1]) {
    const TraceBlend& tb = regions.traceBlend;
    set1f("uWUser", settings.traceBlending ? std::clamp(tb.wUser, 0.0, 1.0) : 1.0);
    set1i("uDistanceWeight", settings.traceBlending && tb.distanceWeight ? 1 : 0);
    set1f("uFalloffMm", tb.distanceFalloffMm);
    set3f("uLensCentre", lens.pose.position);
  }
  if (anyShading) {
    const Lighting& L = scene.lighting;
    glProgramUniform4f(p, loc("uPhong"), static_cast<float>(L.ambient),
                       static_cast<float>(L.diffuse), static_cast<float>(L.specular),
                       static_cast<float>(L.shininess));
    for (int i = 0; i < numLights; ++i) {
      const auto idx = static_cast<int>(i);
      const bool has = i < static_cast<int>(L.lights.size());
      const glm::dvec3 dir = has ? glm::normalize(transformVector(
                                       wv, L.lights[static_cast<std::size_t>(i)].directionView))
                                 : glm::dvec3(0, 0, 1);
      set3f(indexed("uLightDir", idx), dir);
      set3f(indexed("uLightColour", idx),
            has ? L.lights[static_cast<std::size_t>(i)].colour : glm::dvec3(0.0));
    }
  }
  const GLuint zero[4] = {0, 0, 0, 0};
  glNamedBufferSubData(counters_.id(), 0, sizeof(zero), zero);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, counters_.id());
}

std::string GlRaycaster::submitOrPlan(const FrameSnapshot& snapshot, const RenderSettings& settings,
                                      bool planOnly, bool* uploadsReady) {
  if (!planOnly && pending_.size() >= static_cast<std::size_t>(kMaxInFlight)) {
    throw std::logic_error("GlRaycaster::submit(): kMaxInFlight frames pending, collect() first");
  }
  if (builder_) adoptUploads();
  const auto start = std::chrono::steady_clock::now();
  const double cpuStart = threadCpuMs();
  const int uploadsBefore = compileStats_.uploads;
  const GlFrame f = planGl(snapshot, settings, planOnly);
  const int W = f.fp.width, H = f.fp.height;
  RenderResult result;
  result.stats.width = W;
  result.stats.height = H;
  result.depth = depthToolFor(snapshot);
  const glm::dvec3 bg = f.fp.scene->background;
  if (f.ds.empty()) {
    if (planOnly) return {};
    // Nothing visible anywhere: the background, no pass at all.
    result.image = Image(W, f.fp.rowEnd - f.fp.rowBegin);
    for (int i = 0; i < W * result.image.height; ++i) {
      std::uint8_t* px = &result.image.rgba[static_cast<std::size_t>(i) * 4];
      for (int c = 0; c < 3; ++c) {
        px[c] = static_cast<std::uint8_t>(std::lround(std::clamp(bg[c], 0.0, 1.0) * 255.0));
      }
      px[3] = 255;
    }
    evict();
    Pending done;
    done.result = std::move(result);
    done.submitMs =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    pending_.push_back(std::move(done));
    return {};
  }

  if (planOnly) {
    // What the frame needs besides its program (a new volume's texture, shading texel and brick
    // masks: seconds for a large volume on llvmpipe) is made by whoever renders it first.
    bool ready = f.uploaded;
    for (std::size_t i = 0; i < f.ds.size() && ready; ++i) {
      const VolumeEntry& e = *f.ds[i].entry;
      if (f.slotGradient[i]) ready &= e.shadingTexture && e.shadingKind == options_.shading;
    }
    for (std::size_t r = 0; r < f.fp.region.size() && ready; ++r) {
      if (f.marched[r] && f.bricksRegion[r]) {
        ready &= hasBrickMask(*f.ds[static_cast<std::size_t>(f.regionDs[r])].entry,
                              tfs_[f.tfSlots[static_cast<std::size_t>(f.regionTf[r])]].tf);
      }
    }
    if (uploadsReady != nullptr) *uploadsReady = ready;
    return f.key;
  }
  const bool newProgram = programs_.count(f.key) == 0;
  ShaderProgram& prog = program(f.key, f.variant);
  setUniforms(f, prog.id(), settings);

  // Target image, the image at `origin` in it.
  const glm::ivec2 origin = options_.compute ? glm::ivec2(0) : binOrigin(W, H);
  const int targetW = origin.x + W, targetH = origin.y + H;
  if (targetW != targetW_ || targetH != targetH_ || !target_) {
    target_ = makeTexture(GL_TEXTURE_2D);
    glTextureStorage2D(target_.id(), 1, GL_RGBA8, targetW, targetH);
    glNamedFramebufferTexture(fbo_.id(), GL_COLOR_ATTACHMENT0, target_.id(), 0);
    targetW_ = targetW;
    targetH_ = targetH;
  }
  // The band of rows drawn (all of them but for a frame in pieces), in GL rows, bottom up.
  const int bandRows = f.fp.rowEnd - f.fp.rowBegin, bandLow = H - f.fp.rowEnd;
  prog.use();
  if (options_.compute) {
    glBindImageTexture(0, target_.id(), 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
    glDispatchCompute(static_cast<GLuint>((W + 7) / 8), static_cast<GLuint>((bandRows + 7) / 8), 1);
    glMemoryBarrier(GL_FRAMEBUFFER_BARRIER_BIT | GL_PIXEL_BUFFER_BARRIER_BIT |
                    GL_BUFFER_UPDATE_BARRIER_BIT);
  } else {
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, fbo_.id());
    glViewport(origin.x, origin.y, W, H);
    const bool band = bandRows < H;
    if (band) {
      glEnable(GL_SCISSOR_TEST);
      glScissor(origin.x, origin.y + bandLow, W, bandRows);
    }
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glBindVertexArray(vao_.id());
    glDrawArrays(GL_TRIANGLES, 0, 3);
    if (band) glDisable(GL_SCISSOR_TEST);
    glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  }
  // The frame's sample count and pixels are copied out on the GPU's timeline, so the next
  // submit() may reset the counter and redraw the target before this frame is collected.
  Pending out;
  out.newProgram = newProgram;
  out.counterSlot = nextCounter_;
  nextCounter_ = (nextCounter_ + 1) % kMaxInFlight;
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
  glCopyNamedBufferSubData(counters_.id(), sampleCounts_[out.counterSlot].id(), 0, 0,
                           sizeof(GLuint));
  const GLenum err = glGetError();
  if (err != GL_NO_ERROR)
    throw std::runtime_error(fmt::format("GL raycaster: GL error 0x{:x}", err));
  readback_.start(fbo_.id(), origin.x, origin.y + bandLow, W, bandRows);
  evict();
  out.result = std::move(result);
  out.readback = true;
  out.submitMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  out.submitCpuMs = threadCpuMs() - cpuStart;
  out.variant = std::hash<std::string>{}(f.key);
  out.uploads = compileStats_.uploads - uploadsBefore;
  pending_.push_back(std::move(out));
  return {};
}

// ---- background builds ---------------------------------------------------------------------

// A thread with an EGL context and a GlRaycaster of its own that renders each queued frame at 8x8,
// which builds its variant and leaves it in the driver's shader cache. A raycaster has two: one
// for the frames a view waits for, one for the speculative ones, so that a wanted variant never
// queues behind a guess (a build cannot be interrupted, and a cold one takes seconds).
class GlRaycaster::Builder {
  using CompileStats = GlRaycaster::CompileStats;
  using Clock = std::chrono::steady_clock;

 public:
  // On the render thread: the builder's context shares that thread's current one, so the programs
  // it builds (and llvmpipe's machine code for them, made at their first draw) serve the render
  // thread as they are. `niceness` is added to the builder thread's scheduling priority (the
  // speculative builder yields the cores to the render thread and to wanted builds).
  // `yieldTo`: a builder whose queue goes first (this one takes a job only while that one has
  // none); both share `shared`, whose mutex guards them both.
  Builder(const char* name, int niceness, std::shared_ptr<BuildShared> shared,
          const Builder* yieldTo)
      : name_(name),
        niceness_(niceness),
        shared_(std::move(shared)),
        mutex_(shared_->mutex),
        changed_(shared_->changed),
        yieldTo_(yieldTo) {
    try {
      context_ = EglContext::createSharingCurrent();
    } catch (const EglError&) {
      broken_ = true;  // every frame builds on the render thread, as without a builder
    }
    thread_ = std::thread([this] { run(); });
  }
  ~Builder() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    thread_.join();
  }

  // Finished (built, or failed: the render thread's own build then reports the error).
  bool done(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    return broken_ || done_.count(key) > 0;
  }
  // Queued or building here.
  bool has(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    return queued_.count(key) > 0;
  }
  // Being built now.
  bool building(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    return building_ == key;
  }
  // Takes a queued job back (it is wanted now, by the other builder); false when it is not queued
  // or is building.
  bool withdraw(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = std::find_if(jobs_.begin(), jobs_.end(), [&](const Job& j) { return j.key == key; });
    if (it == jobs_.end()) return false;
    jobs_.erase(it);
    queued_.erase(key);
    return true;
  }
  // Waits until `key` is done, at most until `deadline`; true when it is.
  bool waitDone(const std::string& key, Clock::time_point deadline) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_until(lock, deadline, [&] {
      return broken_ || stop_ || done_.count(key) > 0;
    }) && !stop_;
  }
  // An urgent build (a frame someone waits for) goes before the others. `key` names the job (the
  // variant's key, with the uploads it makes when they are what is missing), `programKey` the
  // variant the job leaves to take(). `seed`: the volumes' uploads the render thread has, which
  // the build uses instead of making them again.
  void request(const std::string& key, const std::string& programKey, FrameSnapshot snapshot,
               const RenderSettings& settings, GlOptions options, bool urgent,
               std::map<const Volume*, VolumeEntry> seed) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (broken_ || done_.count(key) > 0) return;
    if (!queued_.insert(key).second) {
      if (!urgent) return;
      auto it =
          std::find_if(jobs_.begin(), jobs_.end(), [&](const Job& j) { return j.key == key; });
      if (it == jobs_.end()) return;  // building now
      Job job = std::move(*it);
      jobs_.erase(it);
      jobs_.push_front(std::move(job));
      return;
    }
    snapshot.viewport.width = snapshot.viewport.height = 8;
    RenderSettings s = settings;
    s.resolutionScale = 1.0;
    s.rowBegin = s.rowEnd = 0;
    options.backgroundBuilds = false;
    Job job{key,     programKey,      std::move(snapshot), s,
            options, std::move(seed), Clock::now(),        urgent};
    if (urgent)
      jobs_.push_front(std::move(job));
    else
      jobs_.push_back(std::move(job));
    changed_.notify_all();
  }
  std::size_t pending() {
    std::lock_guard<std::mutex> lock(mutex_);
    return queued_.size();
  }
  // The builder's own raycaster's compile counts, as of its last finished job.
  CompileStats stats() {
    std::lock_guard<std::mutex> lock(mutex_);
    return stats_;
  }
  void setOnBuilt(std::function<void()> f) {
    std::lock_guard<std::mutex> lock(mutex_);
    onBuilt_ = std::move(f);
  }
  // The program built for `key`, handed over once.
  std::optional<ShaderProgram> take(const std::string& key) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = built_.find(key);
    if (it == built_.end()) return std::nullopt;
    ShaderProgram p = std::move(it->second);
    built_.erase(it);
    return p;
  }

 private:
  // The builder's share of the uploads (textures, shading texels, brick masks: seconds to make
  // for a large volume on llvmpipe) is kept while builds come within this of each other.
  static constexpr std::chrono::seconds kKeepCachesFor{30};
  CompileStats stats_;  // guarded by mutex_
  struct Job {
    std::string key, programKey;
    FrameSnapshot snapshot;
    RenderSettings settings;
    GlOptions options;
    std::map<const Volume*, VolumeEntry> seed;
    Clock::time_point queuedAt;
    bool urgent = false;
  };

  void run() {
    if (niceness_ != 0) {
      // Linux: a thread's nice value is its own (the rest of the process keeps its priority).
      errno = 0;
      const int now = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
      if (errno == 0)
        (void)::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), now + niceness_);
    }
    std::unique_ptr<GlRaycaster> glr;
    if (context_) {
      try {
        context_->makeCurrent();
        glr = std::make_unique<GlRaycaster>();
      } catch (const std::exception&) {
        std::lock_guard<std::mutex> lock(mutex_);
        broken_ = true;
      }
    }
    const bool trace = std::getenv("LENSROOM_BUILD_LOG") != nullptr;
    std::unique_lock<std::mutex> lock(mutex_);
    bool holding = false;  // textures of the last builds, kept while builds keep coming
    while (true) {
      if (holding) {
        if (!changed_.wait_for(lock, kKeepCachesFor, [&] { return stop_ || canStart(); })) {
          glr->releaseCaches();
          holding = false;
          continue;
        }
      } else {
        changed_.wait(lock, [&] { return stop_ || canStart(); });
      }
      if (stop_) break;
      Job job = std::move(jobs_.front());
      jobs_.pop_front();
      building_ = job.key;
      const std::size_t left = jobs_.size();
      // Starts from every upload made so far (the render thread's, with the job, and the builds').
      for (const auto& [v, e] : shared_->made) job.seed.try_emplace(v, e);
      lock.unlock();
      const auto jobStart = Clock::now();
      const CompileStats before = glr ? glr->compileStats() : CompileStats{};
      std::optional<ShaderProgram> program;
      std::map<const Volume*, VolumeEntry> uploads;
      if (glr) {
        try {
          glr->options() = job.options;
          glr->mergeUploads(std::move(job.seed));  // the render thread's and the builds' so far
          (void)glr->render(job.snapshot, job.settings);  // waits for the frame: built and drawn
          glFinish();  // every upload complete before another context binds it
          auto it = glr->programs_.find(job.programKey);
          if (it != glr->programs_.end()) {
            program = std::move(it->second);
            glr->programs_.erase(it);
          }
          uploads = glr->volumes_;  // shares the textures, does not copy them
        } catch (const std::exception&) {
          // The render thread's own build of this frame says what is wrong.
        }
      }
      if (trace && glr) {
        // LENSROOM_BUILD_LOG: one line per build on stderr (docs/gl-raycaster.md).
        const CompileStats after = glr->compileStats();
        auto ms = [](Clock::duration d) {
          return std::chrono::duration<double, std::milli>(d).count();
        };
        std::fprintf(stderr,
                     "lensroom: %s build%s%s: queued %.0f ms, took %.0f ms (link %.0f ms, first "
                     "draw %.0f ms, %d uploads), %zu queued; variant %zx\n",
                     name_, job.urgent ? " (urgent)" : "",
                     job.key == job.programKey ? "" : " with uploads", ms(jobStart - job.queuedAt),
                     ms(Clock::now() - jobStart), after.ms - before.ms,
                     after.firstDrawMs - before.firstDrawMs, after.uploads - before.uploads, left,
                     std::hash<std::string>{}(job.programKey));
      }
      lock.lock();
      for (auto& [v, e] : uploads) shared_->made[v] = std::move(e);
      if (glr) stats_ = glr->compileStats();
      building_.clear();
      queued_.erase(job.key);
      done_.insert(job.key);
      done_.insert(job.programKey);  // built (or failed) with the job's uploads
      if (program) built_.emplace(job.programKey, std::move(*program));
      holding = glr != nullptr;
      const std::function<void()> onBuilt = onBuilt_;
      changed_.notify_all();
      lock.unlock();
      if (onBuilt) onBuilt();
      lock.lock();
    }
    lock.unlock();
    glr.reset();
    context_.reset();
  }

  // A job may start: there is one, and the builder this one yields to has none.
  bool canStart() const {
    return !jobs_.empty() && (yieldTo_ == nullptr || yieldTo_->queued_.empty());
  }

  const char* name_;
  const int niceness_;
  const std::shared_ptr<BuildShared> shared_;
  std::mutex& mutex_;                 // shared_->mutex
  std::condition_variable& changed_;  // shared_->changed: a job queued, started or done
  const Builder* const yieldTo_;
  std::deque<Job> jobs_;
  std::set<std::string> queued_, done_;
  std::string building_;
  // Built and not yet taken; those never taken go with the builder, on the render thread (the
  // share group outlives the builder's context).
  std::map<std::string, ShaderProgram> built_;
  std::function<void()> onBuilt_;
  bool stop_ = false, broken_ = false;
  std::unique_ptr<EglContext> context_;  // made here, current on the builder's thread only
  std::thread thread_;
};

ShaderProgram& GlRaycaster::program(const std::string& key, const VariantPlan& plan) {
  auto it = programs_.find(key);
  if (it != programs_.end()) return it->second;
  for (Builder* b : {builder_.get(), prefetcher_.get()}) {
    if (b == nullptr) continue;
    if (auto built = b->take(key)) return programs_.emplace(key, std::move(*built)).first->second;
  }
  const bool compute = options_.compute;
  ShaderSource source = variantSource(plan);
  std::vector<ShaderStage> stages;
  if (compute) {
    stages = {{GL_COMPUTE_SHADER, "raycast.glsl", "", std::move(source)}};
  } else {
    stages = {{GL_VERTEX_SHADER, "fullscreen.vert.glsl", ""},
              {GL_FRAGMENT_SHADER, "raycast.glsl", "", std::move(source)}};
  }
  // The vertex stage must not see the ray-casting defines it does not declare; they are harmless
  // (#defines only), so one list serves both stages.
  const auto t0 = std::chrono::steady_clock::now();
  auto [pos, inserted] = programs_.emplace(key, ShaderProgram(stages, variantDefines(plan)));
  ++compileStats_.programs;
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  compileStats_.ms += ms;
  if (builder_) {
    // With a builder this should not happen: the frame was not prepare()d, or its builder render
    // failed or chose another variant.
    std::fprintf(
        stderr,
        "lensroom: GL raycaster built a shader variant on the render thread (%.0f ms link)\n", ms);
  }
  return pos->second;
}

void GlRaycaster::releaseCaches() {
  volumes_.clear();
  tfs_.clear();
  programs_.clear();
}

bool GlRaycaster::prepare(const FrameSnapshot& snapshot, const RenderSettings& settings) {
  return requestBuild(snapshot, settings, true);
}

void GlRaycaster::prefetch(const FrameSnapshot& snapshot, const RenderSettings& settings) {
  (void)requestBuild(snapshot, settings, false);
}

void GlRaycaster::adoptUploads() {
  std::map<const Volume*, VolumeEntry> madeThere;
  {
    std::lock_guard<std::mutex> lock(buildShared_->mutex);
    madeThere = std::exchange(buildShared_->made, {});
  }
  mergeUploads(std::move(madeThere));
}

void GlRaycaster::mergeUploads(std::map<const Volume*, VolumeEntry> madeThere) {
  for (auto& [v, made] : madeThere) {
    const auto volume = made.volume.lock();
    if (!volume) continue;
    VolumeEntry* e = findVolumeEntry(volume);
    if (e == nullptr) {
      made.lastUse = frame_;
      volumes_[v] = std::move(made);
      continue;
    }
    if (!e->texture) e->texture = made.texture;
    if (made.shadingTexture && (!e->shadingTexture || e->shadingKind != options_.shading)) {
      e->shadingTexture = made.shadingTexture;
      e->shadingKind = made.shadingKind;
    }
    if (!e->bricks) e->bricks = made.bricks;
    if (e->bricks == made.bricks) e->masks.insert(made.masks.begin(), made.masks.end());
  }
}

bool GlRaycaster::requestBuild(const FrameSnapshot& snapshot, const RenderSettings& settings,
                               bool urgent) {
  std::string key;
  bool uploadsReady = true;
  try {
    key = submitOrPlan(snapshot, settings, true, &uploadsReady);
  } catch (const std::exception&) {
    return true;  // not renderable: submit() throws the same error
  }
  // Without background builds render() builds the variant itself: nothing to wait for elsewhere.
  if (key.empty() || !options_.backgroundBuilds) return true;
  const bool haveProgram = programs_.count(key) > 0;
  if (haveProgram && uploadsReady) return true;
  // A variant already here may still meet new uploads (another volume or TF of the same form):
  // that job has a name of its own. The frame's datasets and TFs name the uploads it makes.
  std::string job = key;
  if (!uploadsReady) {
    std::string uploads;
    const Scene& scene = *snapshot.scene;
    for (const Dataset& d : scene.datasets) {
      uploads += fmt::format("{}@{};", d.id, static_cast<const void*>(&d.frameAt(snapshot.timeUs)));
    }
    for (const auto& [id, tf] : scene.transferFunctions) uploads += tfKey(tf) + ";";
    // After an eviction the same uploads are a new job: the builder made them once, and the
    // render thread would otherwise make them again itself while every view waits.
    job += fmt::format("|uploads {} {:x} #{}", shadingTexelName(options_.shading),
                       std::hash<std::string>{}(uploads), evictions_);
  }
  startBuilders();
  if (builder_->done(job) || prefetcher_->done(job)) return true;
  if (!urgent) {
    // A guess: behind the other guesses, never in front of a wanted build.
    if (!builder_->has(job)) {
      prefetcher_->request(job, key, snapshot, settings, options_, false, volumes_);
    }
    return false;
  }
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double, std::milli>(options_.buildWaitMs));
  // Wanted now: taken from the guesses unless it is building there already.
  Builder* where = builder_.get();
  if (prefetcher_->building(job)) {
    where = prefetcher_.get();
  } else {
    (void)prefetcher_->withdraw(job);
    builder_->request(job, key, snapshot, settings, options_, true, volumes_);
  }
  // A variant the driver's cache has builds in tens of milliseconds: waiting that long is
  // cheaper than a preview (docs/gl-raycaster.md, "Variants built in the background").
  return options_.buildWaitMs > 0 && where->waitDone(job, deadline);
}

void GlRaycaster::startBuilders() {
  if (!buildShared_) buildShared_ = std::make_shared<BuildShared>();
  if (!builder_) builder_ = std::make_unique<Builder>("wanted", 0, buildShared_, nullptr);
  if (!prefetcher_) {
    prefetcher_ = std::make_unique<Builder>("speculative", kSpeculativeNiceness, buildShared_,
                                            builder_.get());
  }
}

void GlRaycaster::setOnBuilt(std::function<void()> onBuilt) {
  if (!options_.backgroundBuilds) return;
  startBuilders();
  builder_->setOnBuilt(onBuilt);
  prefetcher_->setOnBuilt(std::move(onBuilt));
}

std::size_t GlRaycaster::buildsPending() const {
  return (builder_ ? builder_->pending() : 0) + (prefetcher_ ? prefetcher_->pending() : 0);
}

GlRaycaster::CompileStats GlRaycaster::buildStats() const {
  CompileStats s = compileStats_;
  for (Builder* builder : {builder_.get(), prefetcher_.get()}) {
    if (builder == nullptr) continue;
    const CompileStats b = builder->stats();
    s.programs += b.programs;
    s.ms += b.ms;
    s.firstDrawMs += b.firstDrawMs;
    s.uploads += b.uploads;
  }
  return s;
}

}  // namespace lensroom::gl
