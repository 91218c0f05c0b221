// The plain-data model: solids, region segmentation, time, locks, depth tool.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "renderer/core/depth_tool.h"
#include "renderer/core/regions.h"
#include "renderer/core/time.h"

using namespace lensroom;

namespace {
Solid solid(SolidShape shape, glm::dvec3 pos, glm::dvec3 size, glm::dquat q = {1, 0, 0, 0}) {
  Solid s;
  s.shape = shape;
  s.pose.position = pos;
  s.pose.orientation = q;
  s.size = size;
  return s;
}
}  // namespace

TEST(Solids, IntervalsAgreeWithContainment) {
  std::mt19937 rng(7);  // fixed seed
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const glm::dquat q = glm::normalize(glm::dquat(0.9, 0.2, -0.3, 0.1));
  for (SolidShape shape : {SolidShape::Box, SolidShape::Cylinder, SolidShape::Sphere}) {
    const Solid s = solid(shape, {3, -2, 1}, {10, 6, 14}, q);
    int hits = 0;
    for (int n = 0; n < 2000; ++n) {
      Ray r{{U(rng) * 20, U(rng) * 20, U(rng) * 20},
            glm::normalize(glm::dvec3(U(rng), U(rng), U(rng)))};
      const Interval i = intersectSolid(s, r);
      if (i.empty()) continue;
      ++hits;
      // Points just inside the interval are inside, just outside are outside (1e-7 mm margins:
      // the intervals are exact up to rounding of a few operations on ~10 mm values).
      if (i.t1 - i.t0 > 1e-6) {
        EXPECT_TRUE(containsPoint(s, r.at(0.5 * (i.t0 + i.t1))));
        EXPECT_TRUE(containsPoint(s, r.at(i.t0 + 1e-7)));
        EXPECT_TRUE(containsPoint(s, r.at(i.t1 - 1e-7)));
      }
      EXPECT_FALSE(containsPoint(s, r.at(i.t0 - 1e-7)));
      EXPECT_FALSE(containsPoint(s, r.at(i.t1 + 1e-7)));
    }
    EXPECT_GT(hits, 100) << solidShapeName(shape);
  }
}

TEST(Solids, AxisParallelRayOnAFacePlaneIsNotNaN) {
  const Solid box = solid(SolidShape::Box, {0, 0, 0}, {2, 2, 2});
  const Interval i = intersectSolid(box, Ray{{1.0, 0.0, -5.0}, {0, 0, 1}});  // in the x = 1 face
  EXPECT_FALSE(i.empty());
  EXPECT_DOUBLE_EQ(i.t0, 4.0);
  EXPECT_DOUBLE_EQ(i.t1, 6.0);
  EXPECT_TRUE(intersectSolid(box, Ray{{1.5, 0.0, -5.0}, {0, 0, 1}}).empty());
}

TEST(Regions, SegmentsAgreeWithPointClassificationAndPrecedence) {
  RegionGeometry g;
  g.focus = solid(SolidShape::Sphere, {0, 0, 0}, glm::dvec3(10));
  for (int i = 0; i < 5; ++i)
    g.trace.push_back(solid(SolidShape::Cylinder, {i * 3.0, 0, 0}, {6, 6, 12}));
  for (int i = 0; i < 3; ++i)
    g.sculpt.push_back(solid(SolidShape::Box, {-6.0 + i * 2.5, 1, 0}, {4, 4, 30}));
  std::mt19937 rng(11);  // fixed seed
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  int seen[4] = {0, 0, 0, 0};
  for (int n = 0; n < 3000; ++n) {
    Ray r{{U(rng) * 30, -40.0, U(rng) * 15},
          glm::normalize(glm::dvec3(U(rng) * 0.3, 1.0, U(rng) * 0.3))};
    const auto segs = segmentRay(g, r, 0.0, 100.0);
    ASSERT_FALSE(segs.empty());
    EXPECT_EQ(segs.front().t0, 0.0);
    EXPECT_EQ(segs.back().t1, 100.0);
    for (std::size_t k = 0; k < segs.size(); ++k) {
      if (k > 0) {
        EXPECT_EQ(segs[k].t0, segs[k - 1].t1) << "segments tile the ray";
      }
      if (segs[k].t1 - segs[k].t0 < 1e-6) continue;  // too short to probe at its midpoint
      const glm::dvec3 mid = r.at(0.5 * (segs[k].t0 + segs[k].t1));
      EXPECT_EQ(segs[k].region, classifyPoint(g, mid));
      ++seen[static_cast<int>(segs[k].region)];
    }
  }
  for (int i = 0; i < 4; ++i) EXPECT_GT(seen[i], 50) << regionName(static_cast<Region>(i));
}

TEST(Regions, ExactUnionOfManyPosesWhereFloatParityFails) {
  const Ray r{{0, -10, 0.5}, {0, 1, 0}};
  auto insideLength = [&](const RegionGeometry& g) {
    double len = 0.0;
    for (const auto& s : segmentRay(g, r, 0.0, 40.0)) {
      if (s.region == Region::Sculpt) len += s.t1 - s.t0;
    }
    return len;
  };
  // 10^4 saved poses, each shifted 1e-4 mm along the ray: the exact union is one interval from
  // y = -2 to 2 + 0.9999 (integer counts return to zero after the last exit).
  RegionGeometry many;
  for (int i = 0; i < 10000; ++i) {
    many.sculpt.push_back(solid(SolidShape::Box, {0, 1e-4 * i, 0}, glm::dvec3(4)));
  }
  // Endpoints are computed from ~10 mm values: rounding well below 1e-9 mm.
  EXPECT_NEAR(insideLength(many), 4.9999, 1e-9);
  // Section 4.2's float parity with c = 1/7: seven additions and seven subtractions leave
  // +3e-8, so "inside" runs on past the solids to the end of the ray (y = 30).
  RegionGeometry seven;
  for (int i = 0; i < 7; ++i)
    seven.sculpt.push_back(solid(SolidShape::Box, {0, 0, 0}, glm::dvec3(4)));
  EXPECT_DOUBLE_EQ(insideLength(seven), 4.0);
  seven.sculptMethod = SculptMethod::ParityFloat;
  EXPECT_DOUBLE_EQ(insideLength(seven), 32.0) << "the float baseline carries a residue";
}

TEST(Time, SliceHistoryShrinksToTheCurrentSlice) {
  SliceHistory h;
  h.spanUs = 1'000'000;
  h.record(0, 0.2);
  h.record(300'000, 0.4);
  h.record(600'000, 0.7);
  const auto sv = h.subvolume(600'000).value_or(std::make_pair(-1.0, -1.0));
  EXPECT_EQ(sv.first, 0.2);
  EXPECT_EQ(sv.second, 0.7);
  // Scrolling stops: at 1.35 s the entries at 0 and 0.3 s are older than the span.
  const auto later = h.subvolume(1'350'000).value_or(std::make_pair(-1.0, -1.0));
  EXPECT_EQ(later.first, 0.7);
  EXPECT_EQ(later.second, 0.7);
  h.expire(5'000'000);
  EXPECT_EQ(h.entries.size(), 1u) << "the newest entry is always kept";
  EXPECT_EQ(*h.current(5'000'000), 0.7);
}

TEST(Time, LensHistoryRatePauseToggle) {
  LensHistory h;
  h.spanUs = 1'000'000;
  h.rateHz = 10.0;
  Pose p;
  EXPECT_TRUE(h.record(0, p));
  EXPECT_FALSE(h.record(50'000, p)) << "faster than the rate";
  EXPECT_TRUE(h.record(100'000, p));
  for (TimeUs t = 200'000; t <= 1'000'000; t += 100'000) h.record(t, p);
  EXPECT_EQ(h.tracePoses(1'000'000).size(), 11u);
  h.setPaused(true, 1'000'000);
  EXPECT_FALSE(h.record(1'500'000, p));
  EXPECT_EQ(h.tracePoses(9'000'000).size(), 11u) << "paused: frozen";
  h.setPaused(false, 2'000'000);
  EXPECT_EQ(h.tracePoses(2'000'000).size(), 11u) << "resumes where it was";
  EXPECT_EQ(h.tracePoses(2'500'000).size(), 6u) << "then fades";
  h.setEnabled(false);
  EXPECT_TRUE(h.tracePoses(2'500'000).empty());
  EXPECT_FALSE(h.record(3'000'000, p));
}

TEST(TraceBlend, WeightFollowsEquations41And42) {
  TraceBlend b;
  b.wUser = 0.5;
  b.distanceFalloffMm = 100.0;
  const Ray through{{0, -50, 0}, {0, 1, 0}};
  const Ray at40{{40, -50, 0}, {0, 1, 0}};
  EXPECT_DOUBLE_EQ(traceWeight(b, through, {0, 0, 0}), 0.5);
  EXPECT_DOUBLE_EQ(traceWeight(b, at40, {0, 0, 0}), 0.5 * (1.0 - 0.4));
  EXPECT_DOUBLE_EQ(traceWeight(b, Ray{{400, 0, 0}, {0, 1, 0}}, {0, 0, 0}), 0.0);
  b.distanceWeight = false;
  EXPECT_DOUBLE_EQ(traceWeight(b, at40, {0, 0, 0}), 0.5);
}

TEST(Locks, LockedDegreesKeepTheirValues) {
  Pose cur;
  cur.position = {1, 2, 3};
  Pose req;
  req.position = {5, 6, 7};
  req.orientation = quaternionFromAxisAngle({0, 0, 1}, 0.7);
  DofLocks l;
  l.translation = {true, false, true};
  l.rotation = {false, false, true};
  const Pose out = applyLocks(cur, req, l);
  EXPECT_EQ(out.position, glm::dvec3(1, 6, 3));
  // A pure twist about the locked local z is removed entirely (rounding of a few products).
  EXPECT_NEAR(std::fabs(out.orientation.w), 1.0, 1e-12);
}

TEST(DepthTool, LensFractionOfTheContextDepth) {
  glm::dmat4 wv(1.0);
  wv[3] = glm::dvec4(-49.5, -49.5, -49.5, 1.0);  // 100^3 voxels of 1 mm centred on the origin
  const Solid lens = solid(SolidShape::Box, {0, -20, 0}, {20, 30, 20});
  const DepthToolNumbers n = depthToolNumbers({0, 1, 0}, wv, glm::ivec3(100), lens, 0.25, 0.75);
  ASSERT_TRUE(n.valid);
  EXPECT_DOUBLE_EQ(n.contextDepthMm, 100.0);
  EXPECT_DOUBLE_EQ(n.lensStart, 0.15);  // y from -35 to -5 in a box from -50 to 50
  EXPECT_DOUBLE_EQ(n.lensEnd, 0.45);
  EXPECT_NEAR(n.lensFraction, 0.3, 1e-15);
  EXPECT_EQ(n.subvolumeStart, 0.25);
  EXPECT_EQ(n.subvolumeEnd, 0.75);
}
