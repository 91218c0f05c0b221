#include "renderer/core/reference_renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "renderer/core/frame_plan.h"

namespace lensroom {

FrameSnapshot makeSnapshot(const Scene& scene, const std::string& userId) {
  FrameSnapshot s;
  s.scene = std::make_shared<const Scene>(scene);
  s.userId = userId;
  s.timeUs = scene.nowUs;
  if (const User* u = scene.findUser(userId)) s.viewport = u->viewport;
  return s;
}

namespace {

// One dataset frame as the ray sees it.
struct Sampler {
  const Volume* vol = nullptr;
  glm::dmat4 voxelFromWorld{1.0};
  glm::dmat3 worldGradientFromVoxel{1.0};  // transpose(inverse(linear part of worldFromVoxel))
  bool nearest = false;

  Interval box(const Ray& r) const {
    const Ray v = transformRayAffine(voxelFromWorld, r);
    return intersectAabb(v, glm::dvec3(-0.5), glm::dvec3(vol->dims) - 0.5);
  }
  double voxel(int i, int j, int k) const {
    i = std::clamp(i, 0, vol->dims.x - 1);
    j = std::clamp(j, 0, vol->dims.y - 1);
    k = std::clamp(k, 0, vol->dims.z - 1);
    return vol->at(i, j, k);
  }
  // Trilinear over voxel centres, indices clamped to the volume.
  double trilinear(const glm::dvec3& p) const {
    const double fx = std::floor(p.x), fy = std::floor(p.y), fz = std::floor(p.z);
    const int i = static_cast<int>(fx), j = static_cast<int>(fy), k = static_cast<int>(fz);
    const double ax = p.x - fx, ay = p.y - fy, az = p.z - fz;
    const double c00 = voxel(i, j, k) * (1 - ax) + voxel(i + 1, j, k) * ax;
    const double c10 = voxel(i, j + 1, k) * (1 - ax) + voxel(i + 1, j + 1, k) * ax;
    const double c01 = voxel(i, j, k + 1) * (1 - ax) + voxel(i + 1, j, k + 1) * ax;
    const double c11 = voxel(i, j + 1, k + 1) * (1 - ax) + voxel(i + 1, j + 1, k + 1) * ax;
    const double c0 = c00 * (1 - ay) + c10 * ay, c1 = c01 * (1 - ay) + c11 * ay;
    return c0 * (1 - az) + c1 * az;
  }
  double sample(const glm::dvec3& world) const {
    const glm::dvec3 p = transformPoint(voxelFromWorld, world);
    if (nearest) {
      return voxel(static_cast<int>(std::floor(p.x + 0.5)), static_cast<int>(std::floor(p.y + 0.5)),
                   static_cast<int>(std::floor(p.z + 0.5)));
    }
    return trilinear(p);
  }
  glm::dvec3 gradientWorld(const glm::dvec3& world) const {
    const glm::dvec3 p = transformPoint(voxelFromWorld, world);
    glm::dvec3 g;
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 e(0.0);
      e[a] = 1.0;
      g[a] = 0.5 * (trilinear(p + e) - trilinear(p - e));
    }
    return worldGradientFromVoxel * g;
  }
};

struct RegionPlan {
  Assignment a;
  const TransferFunction* tf = nullptr;
  Sampler sampler;
  DepthFrame frame;
};

struct Rgba {
  glm::dvec3 c{0.0};
  double a = 0.0;
  void under(const glm::dvec3& rgb, double alpha) {  // front-to-back, premultiplied
    c += (1.0 - a) * alpha * rgb;
    a += (1.0 - a) * alpha;
  }
  void under(const Rgba& o) {
    c += (1.0 - a) * o.c;
    a += (1.0 - a) * o.a;
  }
};

struct Plan {
  const Scene* scene = nullptr;
  const User* user = nullptr;
  RegionGeometry geometry;
  RegionSet regions;
  RegionPlan region[4];
  std::vector<RegionPlan> shown;  // the shown lenses, as RegionGeometry::lenses orders them
  bool hasContext = false;
  std::optional<Solid> contextClip;
  Camera camera;
  double stepMm = 1.0;
  double refMm = 1.0;
  RenderSettings settings;
  std::vector<glm::dvec3> lightDirWorld;
  std::vector<glm::dvec3> lightColour;
  glm::dvec3 lensCentre{0.0};
  int width = 1, height = 1;
  int rowBegin = 0, rowEnd = 1;
};

Sampler makeSampler(const Dataset& d, TimeUs t, const TransferFunction& tf) {
  Sampler s;
  s.vol = &d.frameAt(t);
  const glm::dmat4 wv = d.worldFromVoxel(t);
  s.voxelFromWorld = glm::inverse(wv);
  s.worldGradientFromVoxel = glm::transpose(glm::inverse(glm::dmat3(wv)));
  s.nearest = tf.kind == TransferFunction::Kind::Labels;
  return s;
}

Plan makePlan(const FrameSnapshot& snap, const RenderSettings& settings) {
  const FramePlan fp = planFrame(snap, settings);
  const Scene& scene = *fp.scene;
  Plan p;
  p.scene = &scene;
  p.user = fp.user;
  p.settings = settings;
  p.camera = p.user->camera;
  p.geometry = fp.geometry;
  p.regions = fp.regions;
  p.contextClip = p.regions.contextClip;
  p.stepMm = settings.step * scene.finestSpacingMm();
  p.refMm = scene.opacityReferenceMm;
  p.lensCentre = p.user->lens.solid.pose.position;
  p.width = fp.width;
  p.height = fp.height;
  p.rowBegin = fp.rowBegin;
  p.rowEnd = fp.rowEnd;
  auto samplerPlan = [&](const PlannedRegion& pr) {
    RegionPlan rp;
    rp.a = pr.assignment;
    rp.frame = pr.frame;
    rp.tf = pr.tf;
    if (pr.dataset != nullptr) rp.sampler = makeSampler(*pr.dataset, snap.timeUs, *pr.tf);
    return rp;
  };
  for (int r = 0; r < 4; ++r) p.region[r] = samplerPlan(fp.region[static_cast<std::size_t>(r)]);
  for (std::size_t k = 4; k < fp.region.size(); ++k) p.shown.push_back(samplerPlan(fp.region[k]));
  // The context region's extent comes from the context dataset even when it is hidden.
  p.hasContext = p.regions[Region::Context].mode != Mode::Hidden;
  const glm::dmat4 worldFromView = p.camera.worldFromView();
  for (const Light& l : scene.lighting.lights) {
    p.lightDirWorld.push_back(glm::normalize(transformVector(worldFromView, l.directionView)));
    p.lightColour.push_back(l.colour);
  }
  return p;
}

// Crossings of one ray are computed in different frames (world, each dataset's voxels, each
// solid's unit frame), so two that coincide exactly differ by a few ulps of the coordinates
// involved. 1e-12 of that scale is ~4500 ulps, far above the rounding and far below any material
// length (1e-7 mm at 1e5 mm from the origin).
constexpr double kRoundingRelative = 1e-12;
double roundingMm(const Ray& ray, double a, double b) {
  const glm::dvec3 o = glm::abs(ray.origin);
  return kRoundingRelative * (1.0 + std::max({o.x, o.y, o.z}) + std::fabs(a) + std::fabs(b));
}

struct Tracer {
  const Plan& p;
  std::int64_t samples = 0;

  bool done(double outerA, const Rgba& acc) const {
    return outerA + (1.0 - outerA) * acc.a >= p.settings.earlyTermination;
  }

  glm::dvec3 shade(const RegionPlan& rp, const glm::dvec3& rgb, const glm::dvec3& world,
                   const Ray& ray) const {
    const Lighting& L = p.scene->lighting;
    const glm::dvec3 g = rp.sampler.gradientWorld(world);
    const double gl = glm::length(g);
    if (gl < 1e-9) return rgb;
    const glm::dvec3 n = -g / gl;
    const glm::dvec3 v = -ray.direction;
    glm::dvec3 diffuse(0.0), specular(0.0);
    for (std::size_t i = 0; i < p.lightDirWorld.size(); ++i) {
      const glm::dvec3 l = p.lightDirWorld[i];
      const glm::dvec3 h = glm::normalize(l + v);
      diffuse += p.lightColour[i] * std::fabs(glm::dot(n, l));
      specular += p.lightColour[i] * std::pow(std::fabs(glm::dot(n, h)), L.shininess);
    }
    return rgb * (L.ambient + L.diffuse * diffuse) + L.specular * specular;
  }

  // Direct volume rendering of [a, b] (already clipped) into acc; chromadepth when chroma.
  void march(const RegionPlan& rp, const Ray& ray, double a, double b, double outerA, Rgba& acc,
             bool chroma, double chromaFront, double chromaBack) {
    if (!(a < b)) return;
    const double len = b - a;
    const double n = std::max(1.0, std::ceil(len / p.stepMm - 1e-9));
    const double s = len / n;
    const double exponent = s / p.refMm;
    const bool shadeOn =
        p.settings.shading && rp.a.shading && rp.tf->kind == TransferFunction::Kind::Piecewise;
    const auto count = static_cast<std::int64_t>(n);
    for (std::int64_t k = 0; k < count; ++k) {
      const glm::dvec3 x = ray.at(a + (static_cast<double>(k) + 0.5) * s);
      ++samples;
      const glm::dvec4 e = rp.tf->evaluate(rp.sampler.sample(x));
      if (!(e.a > 0.0)) continue;
      const double alpha = 1.0 - std::pow(1.0 - std::min(e.a, 1.0), exponent);
      glm::dvec3 rgb(e);
      if (shadeOn) rgb = shade(rp, rgb, x, ray);
      if (chroma) {
        const double span = chromaBack - chromaFront;
        const double u =
            span > 0.0 ? std::clamp((rp.frame.depthOf(x) - chromaFront) / span, 0.0, 1.0) : 0.0;
        rgb *= glm::dvec3(1.0 - u, 0.0, u);
      }
      acc.under(rgb, alpha);
      if (done(outerA, acc)) return;
    }
  }

  // The colour of a slice sample at world point x.
  glm::dvec3 sliceColour(const RegionPlan& rp, const glm::dvec3& x) {
    ++samples;
    const double v = rp.sampler.sample(x);
    if (rp.tf->kind == TransferFunction::Kind::Labels || rp.a.sliceUsesTf) {
      return glm::dvec3(rp.tf->evaluate(v));
    }
    return glm::dvec3(rp.a.windowLevel.grey(v));
  }

  // One opaque slice sample at the plane `depth` if the ray crosses it within [a, b] (the piece
  // already clipped to the box), closed up to rounding: a slice on the region's own face (depth 0
  // or 1 of the lens, 0 or 1 of the context grid) is computed in another frame than the face and
  // lands a few ulps either side of it; it belongs to the region.
  void slice(const RegionPlan& rp, const Ray& ray, double a, double b, double depth, Rgba& acc) {
    const double t = rp.frame.planeT(ray, depth);
    const double tol = roundingMm(ray, a, b);
    if (!(t >= a - tol && t <= b + tol)) return;
    acc.under(sliceColour(rp, ray.at(t)), 1.0);
  }

  // Region `rp` over [a, b] of the ray, returned premultiplied.
  Rgba integrate(const RegionPlan& rp, const Ray& ray, double a, double b, double outerA) {
    Rgba acc;
    if (rp.a.mode == Mode::Hidden || !(a < b)) return acc;
    const Interval box = rp.sampler.box(ray);
    const double ca = std::max(a, box.t0), cb = std::min(b, box.t1);
    // A piece no longer than the rounding of its ends is a sliver between coincident faces (a
    // lens on the volume box): no material, even for an opaque TF that any sample would saturate.
    if (!(cb - ca > roundingMm(ray, ca, cb))) return acc;
    switch (rp.a.mode) {
      case Mode::Volume:
        march(rp, ray, ca, cb, outerA, acc, false, 0.0, 1.0);
        break;
      case Mode::Slice:
        slice(rp, ray, ca, cb, rp.a.sliceDepth, acc);
        break;
      case Mode::Subvolume: {
        const double front = std::min(rp.a.subvolumeFront, rp.a.subvolumeBack);
        const double back = std::max(rp.a.subvolumeFront, rp.a.subvolumeBack);
        const double tf = rp.frame.planeT(ray, front), tb = rp.frame.planeT(ray, back);
        if (std::isnan(tf) || std::isnan(tb)) {
          // Ray parallel to the planes: inside the slab for all t or never.
          const double d = rp.frame.depthOf(ray.origin);
          if (d >= front && d <= back) {
            march(rp, ray, ca, cb, outerA, acc, rp.a.chromadepth, front, back);
          }
          break;
        }
        const double s0 = std::max(ca, std::min(tf, tb)), s1 = std::min(cb, std::max(tf, tb));
        march(rp, ray, s0, s1, outerA, acc, rp.a.chromadepth, front, back);
        if (!done(outerA, acc)) slice(rp, ray, ca, cb, back, acc);
        break;
      }
      case Mode::Hidden:
        break;
    }
    return acc;
  }

  Interval contextInterval(const Ray& ray) const {
    const RegionPlan& rp = p.region[static_cast<int>(Region::Context)];
    if (rp.a.mode == Mode::Hidden) return {};
    Interval i = rp.sampler.box(ray);
    if (p.contextClip) i = intersect(i, intersectSolid(*p.contextClip, ray));
    return i;
  }

  Rgba trace(const Ray& ray) {
    Rgba acc;
    const std::vector<RegionSegment> segs = segmentRay(p.geometry, ray, 0.0, kInf);
    const Interval ctx = contextInterval(ray);
    const RegionPlan& context = p.region[static_cast<int>(Region::Context)];
    double w = -1.0;  // trace weight, computed once per pixel when needed
    for (const RegionSegment& seg : segs) {
      if (done(0.0, acc)) break;
      const RegionPlan& rp = seg.shownLens >= 0 ? p.shown[static_cast<std::size_t>(seg.shownLens)]
                                                : p.region[static_cast<int>(seg.region)];
      if (seg.region == Region::Context) {
        acc.under(integrate(rp, ray, std::max(seg.t0, ctx.t0), std::min(seg.t1, ctx.t1), acc.a));
        continue;
      }
      if (seg.region == Region::Trace) {
        if (w < 0.0) {
          w = p.settings.traceBlending ? traceWeight(p.regions.traceBlend, ray, p.lensCentre) : 1.0;
        }
        const double finiteEnd = std::min(seg.t1, ctx.t1);
        const Rgba c = integrate(context, ray, std::max(seg.t0, ctx.t0), finiteEnd, acc.a);
        const Rgba t = integrate(rp, ray, seg.t0, seg.t1, acc.a);
        Rgba blended;
        blended.c = (1.0 - w) * c.c + w * t.c;
        blended.a = (1.0 - w) * c.a + w * t.a;
        acc.under(blended);
        continue;
      }
      acc.under(integrate(rp, ray, seg.t0, seg.t1, acc.a));
    }
    return acc;
  }
};

std::uint8_t to8(double v) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

}  // namespace

DepthToolNumbers depthToolFor(const FrameSnapshot& snap) {
  DepthToolNumbers none;
  if (!snap.scene) return none;
  const User* u = snap.scene->findUser(snap.userId);
  if (u == nullptr) return none;
  const RegionSet r = resolvedRegionsAt(*u, snap.timeUs);
  const Dataset* d = snap.scene->findDataset(r[Region::Context].dataset);
  if (d == nullptr || d->frames.empty() || !u->lens.enabled) return none;
  const Assignment& f = r[Region::Focus];
  double s0 = 0.0, s1 = 1.0;
  if (f.mode == Mode::Slice) {
    s0 = s1 = f.sliceDepth;
  } else if (f.mode == Mode::Subvolume) {
    s0 = f.subvolumeFront;
    s1 = f.subvolumeBack;
  }
  return depthToolNumbers(u->camera.forward(), d->worldFromVoxel(snap.timeUs),
                          d->frameAt(snap.timeUs).dims, u->lens.solid, s0, s1);
}

RayResult traceReferencePixel(const FrameSnapshot& snapshot, const RenderSettings& settings,
                              int width, int height, double x, double y) {
  const Plan plan = makePlan(snapshot, settings);
  Tracer tr{plan};
  const Rgba acc = tr.trace(pixelRay(plan.camera, width, height, x, y));
  return {acc.c, acc.a, tr.samples};
}

RenderResult ReferenceRenderer::render(const FrameSnapshot& snapshot,
                                       const RenderSettings& settings) {
  const auto start = std::chrono::steady_clock::now();
  const Plan plan = makePlan(snapshot, settings);
  const int w = plan.width, h = plan.height;
  const int rowBegin = plan.rowBegin, rowEnd = plan.rowEnd;
  RenderResult result;
  result.image = Image(w, rowEnd - rowBegin);
  const int tile = std::max(1, settings.tileSize);
  const int tilesX = (w + tile - 1) / tile, tilesY = (rowEnd - rowBegin + tile - 1) / tile;
  const int tiles = tilesX * tilesY;
  std::vector<std::int64_t> tileSamples(static_cast<std::size_t>(tiles), 0);
  std::atomic<int> next{0};
  const glm::dvec3 bg = plan.scene->background;
  auto worker = [&]() {
    for (;;) {
      const int t = next.fetch_add(1);
      if (t >= tiles) return;
      Tracer tr{plan};
      const int x0 = (t % tilesX) * tile, y0 = rowBegin + (t / tilesX) * tile;
      for (int y = y0; y < std::min(rowEnd, y0 + tile); ++y) {
        for (int x = x0; x < std::min(w, x0 + tile); ++x) {
          const Rgba acc = tr.trace(pixelRay(plan.camera, w, h, x, y));
          const glm::dvec3 c = acc.c + (1.0 - acc.a) * bg;
          std::uint8_t* px = result.image.pixel(x, y - rowBegin);
          px[0] = to8(c.r);
          px[1] = to8(c.g);
          px[2] = to8(c.b);
          px[3] = 255;
        }
      }
      tileSamples[static_cast<std::size_t>(t)] = tr.samples;
    }
  };
  int threads = settings.threads > 0
                    ? settings.threads
                    : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min(threads, tiles);
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  for (auto s : tileSamples) result.stats.samples += s;
  result.stats.width = w;
  result.stats.height = h;
  result.depth = depthToolFor(snapshot);
  result.stats.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace lensroom
