// Stress suite, unit level (docs/stress.md): geometry, quaternions, opacity correction, transfer
// functions and time at the edges of their ranges, each against a closed form or an invariant.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "renderer/core/phantoms.h"
#include "renderer/core/scene_file.h"
#include "testkit/scenes.h"
#include "testkit/stress_cases.h"
#include "tests/support/test_support.h"

using namespace lensroom;
using namespace lensroom::test;

namespace {

FrameSnapshot snap(const Scene& s) {
  return makeSnapshot(s, "main");
}

// A box of constant density 1 with the given voxel grid and worldFromVoxel, seen along the
// camera's forward direction by one orthographic pixel; context only, TF alpha per reference mm.
Scene constantBoxScene(const Volume& v, const Camera& cam, double alpha, double refMm) {
  Scene s = emptyScene(1, cam);
  s.datasets.push_back(makeDataset("box", v));
  s.transferFunctions["white"] = constantTf(glm::dvec3(1.0), alpha);
  s.users[0].regions[Region::Context] = assignment("box", "white", Mode::Volume);
  s.opacityReferenceMm = refMm;
  return s;
}

Volume constantVolume(glm::ivec3 dims, const glm::dmat4& worldFromVoxel) {
  Volume v = stress::gridVolume(dims, [](int, int, int) { return 1.0; });
  v.worldFromVoxel = worldFromVoxel;
  return v;
}

glm::dmat4 centredGrid(glm::ivec3 dims, glm::dvec3 spacing) {
  glm::dmat4 m(1.0);
  for (int a = 0; a < 3; ++a) m[a][a] = spacing[a];
  m[3] = glm::dvec4(-(glm::dvec3(dims) - 1.0) * 0.5 * spacing, 1.0);
  return m;
}

Camera orthoAlong(glm::dvec3 dir, glm::dvec3 centre, double height) {
  Camera c;
  c.projection = Projection::Orthographic;
  c.eye = centre - 1e4 * dir;  // far outside every box here
  c.target = centre;
  c.up = std::fabs(dir.z) > 0.9 ? glm::dvec3(0, 1, 0) : glm::dvec3(0, 0, 1);
  c.orthoHeightMm = height;
  return c;
}

}  // namespace

// Spacing 0.01 mm to 10 mm, anisotropic 0.3 x 0.3 x 5, the flat and the needle grids: a constant
// box crossed along each axis integrates to exactly 1 - (1 - a)^(L / ref), L = dims * spacing, with
// ceil(L / stepMm) samples (stepMm = step * finest spacing).
TEST(StressNumerics, ConstantBoxIsBeerLambertAcrossSpacingsAndShapes) {
  struct Grid {
    glm::ivec3 dims;
    glm::dvec3 spacing;
  };
  const Grid grids[] = {{{8, 8, 8}, glm::dvec3(0.01)},
                        {{8, 8, 8}, glm::dvec3(10.0)},
                        {{8, 8, 8}, {0.3, 0.3, 5.0}},
                        {{512, 512, 2}, glm::dvec3(1.0)},
                        {{4, 4, 2000}, glm::dvec3(1.0)}};
  const double alpha = 0.002;
  for (const Grid& g : grids) {
    const Volume v = constantVolume(g.dims, centredGrid(g.dims, g.spacing));
    const double finest = std::min({g.spacing.x, g.spacing.y, g.spacing.z});
    for (int axis = 0; axis < 3; ++axis) {
      glm::dvec3 dir(0.0);
      dir[axis] = 1.0;
      const double len = g.dims[axis] * g.spacing[axis];
      // The reference thickness follows the spacing, so every case is a moderate opacity.
      const double ref = finest;
      Scene s = constantBoxScene(v, orthoAlong(dir, glm::dvec3(0.0), finest), alpha, ref);
      const RayResult r = traceReferencePixel(snap(s), exactSettings(0.5), 1, 1, 0, 0);
      const double expected = 1.0 - std::pow(1.0 - alpha, len / ref);
      // A few thousand multiplications of numbers near 1: relative rounding ~1e-16 each.
      EXPECT_NEAR(r.alpha, expected, 1e-11 * std::max(1.0, len / ref))
          << g.dims.x << "x" << g.dims.y << "x" << g.dims.z << " axis " << axis;
      EXPECT_EQ(r.samples, static_cast<std::int64_t>(std::ceil(len / (0.5 * finest) - 1e-9)));
    }
  }
}

// An oblique worldFromVoxel (37 degrees about x, then about z), a dataset near 1e5 mm and spacings
// of 0.01 and 10 mm: moving (or scaling) volume, lens and camera together is a similarity, so every
// pixel's colour must stay what it was (opacity reference scaled along, so thickness/ref is kept).
TEST(StressNumerics, PixelsInvariantUnderSimilarityOfTheWholeScene) {
  const int n = 12;
  Scene base = emptyScene(n, orthoCamera(20.0));
  base.users[0].camera.projection = Projection::Perspective;
  base.users[0].camera.eye = {9.0, -40.0, 6.0};
  base.datasets.push_back(makeDataset("s", phantoms::sphere(16, 6.0f)));
  base.transferFunctions["ctx"] = rampTf({0.2, 0.9, 0.3}, 0.3);
  base.transferFunctions["foc"] = rampTf({1.0, 0.3, 0.1}, 0.7);
  User& u = base.users[0];
  u.regions[Region::Context] = assignment("s", "ctx", Mode::Volume);
  u.regions[Region::Focus] = assignment("s", "foc", Mode::Volume);
  u.lens.enabled = true;
  u.lens.solid = {
      SolidShape::Cylinder, {{1.0, -1.0, 0.5}, quaternionFromAxisAngle({1, 2, 3}, 0.4)}, {7, 6, 9}};
  const stress::RayImage ref = stress::traceAll(snap(base), exactSettings(0.5), n, n);

  struct Similarity {
    const char* name;
    double scale;
    glm::dquat rotation;
    glm::dvec3 translation;
    double tolerance;  // on premultiplied colour; why: see each entry
  };
  const glm::dquat r37 = quaternionFromAxisAngle({0, 0, 1}, glm::radians(37.0)) *
                         quaternionFromAxisAngle({1, 0, 0}, glm::radians(37.0));
  const Similarity sims[] = {
      // Scaling by a power of ten is inexact in binary: sample positions move by ~1e-16 relative.
      {"spacing 0.01 mm", 0.01, glm::dquat(1, 0, 0, 0), glm::dvec3(0.0), 1e-9},
      {"spacing 10 mm", 10.0, glm::dquat(1, 0, 0, 0), glm::dvec3(0.0), 1e-9},
      // A rotated grid: every sample's voxel coordinate carries a rounding of ~1e-15 voxels.
      {"oblique 37 deg", 1.0, r37, glm::dvec3(0.0), 1e-9},
      // Coordinates near 1e5 keep ~1e-11 mm of absolute precision in double: far below a voxel.
      {"origin near 1e5 mm", 1.0, glm::dquat(1, 0, 0, 0), glm::dvec3(1e5, -1e5, 1e5), 1e-7},
  };
  for (const Similarity& sim : sims) {
    const glm::dmat4 rot = glm::mat4_cast(sim.rotation);
    glm::dmat4 m = rot * sim.scale;
    m[3] = glm::dvec4(sim.translation, 1.0);
    auto point = [&](glm::dvec3 p) { return transformPoint(m, p); };
    Scene s = base;
    s.datasets[0].registration = m;
    s.opacityReferenceMm *= sim.scale;
    User& v = s.users[0];
    v.camera.eye = point(v.camera.eye);
    v.camera.target = point(v.camera.target);
    v.camera.up = transformVector(rot, v.camera.up);
    v.lens.solid.pose.position = point(v.lens.solid.pose.position);
    v.lens.solid.pose.orientation = sim.rotation * v.lens.solid.pose.orientation;
    v.lens.solid.size *= sim.scale;
    const stress::RayImage got = stress::traceAll(snap(s), exactSettings(0.5), n, n);
    ASSERT_EQ(stress::badPixels(got), 0) << sim.name;
    double worst = 0.0;
    for (std::size_t i = 0; i < got.px.size(); ++i) {
      worst = std::max(worst, glm::length(got.px[i].rgb - ref.px[i].rgb));
      EXPECT_EQ(got.px[i].samples, ref.px[i].samples) << sim.name << " pixel " << i;
    }
    EXPECT_LE(worst, sim.tolerance) << sim.name;
  }
}

// Slab tests at the faces: a ray in a face plane is inside (closed box); a direction of -0.0 or a
// subnormal component never yields NaN; a ray through two corners has the full diagonal.
TEST(StressNumerics, SlabTestOnFacesEdgesCornersAndSubnormalDirections) {
  const glm::dvec3 lo(-7.5), hi(7.5);
  for (double o : {-7.5, 7.5}) {
    // The tiny component points across the face the ray lies in: (lo - o) is 0 there, and a
    // subnormal's reciprocal overflows, so 0 * inf must not turn into NaN or an empty interval.
    for (double dx : {0.0, -0.0, 1e-310, -1e-310, 5e-324, -5e-324}) {
      const Ray r{{o, -100.0, 0.0}, glm::dvec3(dx, 1.0, 0.0)};
      const Interval i = intersectAabb(r, lo, hi);
      ASSERT_FALSE(std::isnan(i.t0) || std::isnan(i.t1)) << o << " " << dx;
      // Over the box the ray moves < 1e-300 mm across the face: it stays in, [92.5, 107.5].
      EXPECT_EQ(i.t0, 92.5) << o << " " << dx;
      EXPECT_EQ(i.t1, 107.5) << o << " " << dx;
    }
  }
  const Ray diag{glm::dvec3(40.0, -40.0, 40.0), glm::normalize(glm::dvec3(-1.0, 1.0, -1.0))};
  const Interval d = intersectAabb(diag, lo, hi);
  // Exact geometry: entry at the corner (7.5, -7.5, 7.5), 32.5 sqrt(3) from the eye; both ends
  // come from one division each, so a few ulps.
  EXPECT_NEAR(d.t0, 32.5 * std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(d.length(), 15.0 * std::sqrt(3.0), 1e-12);
  // Lens solids: a sphere of 1e-6 mm hit through its centre, a tangent ray, a cylinder along its
  // axis.
  Solid tiny{SolidShape::Sphere, {}, glm::dvec3(1e-6)};
  const Interval ti = intersectSolid(tiny, Ray{{0, -100, 0}, {0, 1, 0}});
  // The chord is the diameter; both ends are t ~ 100, one ulp of which is 1.4e-14.
  EXPECT_NEAR(ti.length(), 1e-6, 3e-14);
  Solid ball{SolidShape::Sphere, {}, glm::dvec3(10.0)};
  const Interval tangent = intersectSolid(ball, Ray{{5.0, -100, 0}, {0, 1, 0}});
  EXPECT_FALSE(std::isnan(tangent.t0) || std::isnan(tangent.t1));
  EXPECT_LE(tangent.length(), 1e-6);  // a tangent: zero up to the sqrt of rounding
  Solid cyl{SolidShape::Cylinder, {}, {4, 4, 9}};
  const Interval axial = intersectSolid(cyl, Ray{{0, 0, -50}, {0, 0, 1}});
  EXPECT_EQ(axial.t0, 45.5);
  EXPECT_EQ(axial.t1, 54.5);
}

// Quaternions at the edge of the accepted tolerance, 180-degree rotations and hours of composed
// small rotations (renormalised each step, as a tracker's input is).
TEST(StressNumerics, QuaternionsAtToleranceEdgeAndHalfTurns) {
  for (double n : {1.0 - 0.999e-3, 1.0 + 0.999e-3}) {
    const auto q = renormalisedQuaternion(glm::dquat(n * 0.6, n * 0.8, 0.0, 0.0));
    ASSERT_TRUE(q) << n;
    EXPECT_NEAR(glm::length(*q), 1.0, 1e-15) << n;  // one division by the norm: 1 ulp
  }
  for (double n : {1.0 - 1.001e-3, 1.0 + 1.001e-3, 0.0, 1e200}) {
    std::string why;
    EXPECT_FALSE(renormalisedQuaternion(glm::dquat(n, 0.0, 0.0, 0.0), &why)) << n;
    EXPECT_FALSE(why.empty());
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(renormalisedQuaternion(glm::dquat(nan, 0, 0, 0)));
  EXPECT_FALSE(renormalisedQuaternion(glm::dquat(1, kInf, 0, 0)));

  // Half turns: looking along -z with every up, and along each axis with its opposite as "up".
  const glm::dvec3 dirs[] = {{0, 0, -1}, {0, 0, 1}, {1, 0, 0}, {-1, 0, 0}, {0, -1, 0}, {0, 1, 0}};
  for (const glm::dvec3& d : dirs) {
    for (const glm::dvec3& up : dirs) {
      const glm::dquat q = quaternionLookAlong(d, up);
      ASSERT_TRUE(std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) &&
                  std::isfinite(q.z));
      EXPECT_NEAR(glm::length(q), 1.0, 1e-15);
      // Exact rotation matrices (entries 0, +-1) give the axis to within a few ulps.
      EXPECT_NEAR(glm::length(q * glm::dvec3(0, 0, 1) - d), 0.0, 1e-15);
    }
  }
  const glm::dquat half = quaternionFromAxisAngle({0, 1, 0}, M_PI);
  EXPECT_NEAR(glm::length(half * glm::dvec3(1, 0, 0) - glm::dvec3(-1, 0, 0)), 0.0, 1e-15);
  // applyLocks with a 180-degree request about a locked and about a free axis.
  const Pose start;
  DofLocks lockZ;
  lockZ.rotation[2] = true;
  Pose req;
  req.orientation = quaternionFromAxisAngle({0, 0, 1}, M_PI);
  EXPECT_NEAR(glm::length(applyLocks(start, req, lockZ).orientation - start.orientation), 0.0,
              1e-15);
  req.orientation = quaternionFromAxisAngle({1, 0, 0}, M_PI);
  const Pose swung = applyLocks(start, req, lockZ);
  EXPECT_NEAR(glm::length(swung.axis(2) - glm::dvec3(0, 0, -1)), 0.0, 1e-15);
}

TEST(StressNumerics, HoursOfSmallRotationsStayUnitAndOnTheClosedForm) {
  // Three hours at 60 Hz of small tracker steps about one axis: the product must be the rotation by
  // the summed angle, and unit length, because every step is renormalised (as applyLocks does).
  const int steps = 3 * 3600 * 60;
  const glm::dvec3 axis = glm::normalize(glm::dvec3(1.0, -2.0, 0.5));
  std::mt19937_64 rng(11);
  Pose p;
  double total = 0.0;
  DofLocks none;
  for (int i = 0; i < steps; ++i) {
    // Angles in (0, 1e-3] rad, drawn from the raw 64-bit engine (portable; no std distribution).
    const double a = 1e-3 * static_cast<double>((rng() >> 11) + 1) / 9007199254740992.0;
    total += a;
    Pose req = p;
    req.orientation = p.orientation * quaternionFromAxisAngle(axis, a);
    p = applyLocks(p, req, none);
  }
  EXPECT_NEAR(glm::length(p.orientation), 1.0, 1e-15);
  const glm::dquat expected = quaternionFromAxisAngle(axis, std::fmod(total, 4.0 * M_PI));
  // 648000 products, each with a rounding of ~1e-16: a random walk of ~1e-13, bound 1e-10.
  const double err =
      std::min(glm::length(p.orientation - expected), glm::length(p.orientation + expected));
  EXPECT_LT(err, 1e-10) << "after " << total << " rad";
  // A tracker's absolute pose can ask for any rotation at once: fully locked, the lens stays as it
  // is; with x and y locked only the twist about the free local z remains.
  Pose cur;
  cur.orientation = quaternionFromAxisAngle({0.2, 1, 0}, 0.6);
  Pose big;
  big.orientation = cur.orientation * quaternionFromAxisAngle({1, 1, 0}, M_PI / 2) *
                    quaternionFromAxisAngle({0, 0, 1}, 0.3);
  DofLocks xyz;
  xyz.rotation = {true, true, true};
  EXPECT_EQ(applyLocks(cur, big, xyz).orientation, cur.orientation);
  DofLocks xy;
  xy.rotation = {true, true, false};
  const glm::dquat d = glm::inverse(cur.orientation) * applyLocks(cur, big, xy).orientation;
  EXPECT_NEAR(d.x, 0.0, 1e-15);  // no rotation about the locked axes is left
  EXPECT_NEAR(d.y, 0.0, 1e-15);
  EXPECT_GT(std::fabs(d.z), 1e-3);  // the free axis keeps its twist
  // With every rotation locked the orientation must not move at all, however long the input runs.
  DofLocks all;
  all.rotation = {true, true, true};
  Pose held;
  held.orientation = quaternionFromAxisAngle({0, 1, 1}, 0.7);
  const glm::dquat start = held.orientation;
  for (int i = 0; i < 100000; ++i) {
    Pose req = held;
    req.orientation = held.orientation * quaternionFromAxisAngle({1, 0.3, -0.2}, 1e-3);
    held = applyLocks(held, req, all);
  }
  // Fully locked means the current orientation is kept exactly: not even rounding accumulates.
  EXPECT_EQ(held.orientation, start);
}

// Opacity correction 1 - (1 - a)^k for k = step / reference from 1/64 to 8, a from 1e-6 to 1: the
// double form against long double -expm1(k log1p(-a)); composited over 1/k steps it must give back
// a (one reference slab). The float form (what a GPU evaluates) stays within 8-bit precision.
TEST(StressNumerics, OpacityCorrectionStepsFrom1_64To8InFloatAndDouble) {
  const double alphas[] = {1e-6, 1e-3, 0.1, 0.5, 0.999, 1.0 - 1e-7, 1.0};
  for (int e = -6; e <= 3; ++e) {
    const double k = std::ldexp(1.0, e);  // 1/64 .. 8
    for (double a : alphas) {
      const double d = 1.0 - std::pow(1.0 - a, k);
      const long double exact =
          a == 1.0
              ? 1.0L
              : -std::expm1(static_cast<long double>(k) * std::log1p(-static_cast<long double>(a)));
      // The double form loses relative precision only through 1 - a (~1e-16 absolute).
      EXPECT_NEAR(d, static_cast<double>(exact), 1e-15 * std::max(1.0, k))
          << "a " << a << " k " << k;
      const float af = static_cast<float>(a);
      const float f = 1.0f - std::pow(1.0f - af, static_cast<float>(k));
      ASSERT_TRUE(std::isfinite(f) && f >= 0.0f && f <= 1.0f) << a << " " << k;
      // Composite 1/k corrected samples (k <= 1) or evaluate once (k > 1): the opacity of k slabs.
      double comp = 0.0;
      float compF = 0.0f;
      const int count = k < 1.0 ? static_cast<int>(1.0 / k) : 1;
      for (int i = 0; i < count; ++i) {
        comp += (1.0 - comp) * d;
        compF += (1.0f - compF) * f;
      }
      const double want = 1.0 - std::pow(1.0 - a, k * count);
      EXPECT_NEAR(comp, want, 1e-13) << "a " << a << " k " << k;
      EXPECT_LE(comp, 1.0);
      EXPECT_LE(compF, 1.0f);
      // float: 1 - a is exact to 6e-8 relative, pow to a few ulps, 64 compositing steps add ~4e-6;
      // 1e-5 is 1/400 of an 8-bit level.
      EXPECT_NEAR(compF, want, 1e-5) << "float a " << a << " k " << k;
    }
  }
}

// Transfer functions: a single-value spike, coincident points (a step), fully opaque and fully
// transparent; alpha saturates after one opaque sample and never exceeds 1.
TEST(StressNumerics, SpikeStepOpaqueAndTransparentTransferFunctions) {
  TransferFunction spike;
  spike.colour = {{0.0, glm::dvec3(1.0)}};
  spike.opacity = {{0.5, 0.0}, {0.5, 1.0}, {0.5, 0.0}};
  for (double v : {0.5 - 1e-12, 0.5, 0.5 + 1e-12, -1e30, 1e30}) {
    const glm::dvec4 e = spike.evaluate(v);
    EXPECT_TRUE(std::isfinite(e.a) && e.a >= 0.0 && e.a <= 1.0) << v;
  }
  TransferFunction stepTf;
  stepTf.colour = {{0.0, glm::dvec3(1.0)}};
  stepTf.opacity = {{0.3, 0.0}, {0.3, 1.0}};
  EXPECT_EQ(stepTf.evaluate(0.3).a, 0.0);  // at the step itself the first point holds
  EXPECT_EQ(stepTf.evaluate(0.3 + 1e-12).a, 1.0);
  TransferFunction narrow = spike;
  narrow.opacity = {{0.49, 0.0}, {0.5, 1.0}, {0.51, 0.0}};
  EXPECT_EQ(narrow.evaluate(0.5).a, 1.0);
  EXPECT_NEAR(narrow.evaluate(0.505).a, 0.5, 1e-12);  // linear between the points

  // A 16 mm constant box: opaque gives alpha 1 after the first sample and stops there.
  for (double alpha : {1.0, 0.999, 0.0}) {
    Scene s = emptyScene(4, orthoCamera(8.0));
    s.datasets.push_back(makeDataset("c", makeVolume(16, [](int, int, int) { return 1.0; })));
    s.transferFunctions["t"] = constantTf({0.3, 0.6, 0.9}, alpha);
    s.users[0].regions[Region::Context] = assignment("c", "t", Mode::Volume);
    s.background = {0.25, 0.5, 0.75};
    // 16 mm at step 0.3 mm: n = ceil(16 / 0.3) = 54 samples of s = 16/54 = 0.296 mm each.
    RenderSettings rs = exactSettings(0.3);
    rs.earlyTermination = 0.999;
    const RayResult r = traceReferencePixel(snap(s), rs, 4, 4, 1, 2);
    if (alpha == 1.0) {
      EXPECT_EQ(r.alpha, 1.0);
      EXPECT_EQ(r.samples, 1);  // early termination right after the first sample
    } else if (alpha == 0.999) {
      // Per sample 1 - 0.001^0.296 = 0.871; after 3 samples A = 0.9978, after 4 A = 0.9997: the
      // 0.999 threshold falls well between them, so exactly 4 samples are taken.
      EXPECT_EQ(r.samples, 4);
      EXPECT_LE(r.alpha, 1.0);
    } else {
      EXPECT_EQ(r.alpha, 0.0);
      const RenderResult img = ReferenceRenderer().render(snap(s), rs);
      for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 4; ++x) {
          ASSERT_EQ(img.image.pixel(x, y)[0], 64);   // round(0.25 * 255)
          ASSERT_EQ(img.image.pixel(x, y)[1], 128);  // round(0.5 * 255)
          ASSERT_EQ(img.image.pixel(x, y)[2], 191);  // round(0.75 * 255)
        }
      }
    }
  }
}
