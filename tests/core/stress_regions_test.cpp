// Stress suite, regions (docs/stress.md): slices lying exactly on region faces, solids coincident
// with the volume box, and unions of thousands of solids, each against its exact answer.
#include <gtest/gtest.h>

#include <cmath>

#include "testkit/scenes.h"
#include "testkit/stress_cases.h"
#include "tests/support/test_support.h"

using namespace lensroom;
using namespace lensroom::test;

namespace {

FrameSnapshot snap(const Scene& s) {
  return makeSnapshot(s, "main");
}

}  // namespace

// tests/stress/slices-on-faces.json: the focus sub-volume [0, 1] puts its back slice on the lens's
// back face, the context slice at depth 0 lies on the volume's front face. Every ray that crosses a
// slice plane inside its region must show it (opaque), whatever the rounding of the two crossings.
TEST(StressRegions, SlicesOnRegionFacesShowOnEveryPixel) {
  const Scene s = stress::loadCase("slices-on-faces", artifactDir("stress-volumes"));
  const User& u = *s.findUser("main");
  const int n = 48;  // a finer grid than the case's own, so that more rays meet the faces
  RenderSettings rs = exactSettings(0.5);
  int inLens = 0, inBox = 0;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const Ray r = pixelRay(u.camera, n, n, x, y);
      // The camera looks along +z: the pixel's (x, y) in world, 0.1 mm clear of every edge.
      const double px = std::fabs(r.origin.x), py = std::fabs(r.origin.y);
      const double lensHalf = 4.5, boxHalf = 7.5;
      const RayResult res = traceReferencePixel(snap(s), rs, n, n, x, y);
      if (px < lensHalf - 0.1 && py < lensHalf - 0.1) {
        ++inLens;
        // The context slice at the front face is met first, before the lens: opaque.
        EXPECT_EQ(res.alpha, 1.0) << "pixel " << x << "," << y << " (context slice, front face)";
      } else if (px < boxHalf - 0.1 && py < boxHalf - 0.1 &&
                 (px > lensHalf + 0.1 || py > lensHalf + 0.1)) {
        ++inBox;
        EXPECT_EQ(res.alpha, 1.0) << "pixel " << x << "," << y << " (context slice, front face)";
      }
    }
  }
  EXPECT_GT(inLens, 300);  // (8.8 / 24 * 48)^2 ~ 310 pixels
  EXPECT_GT(inBox, 500);   // (14.8^2 - 9^2) / 0.5^2 ~ 550 pixels

  // The focus's back slice alone (context hidden): every ray through the lens's cross-section ends
  // on the slice at the back face.
  Scene f = s;
  f.users[0].regions[Region::Context].mode = Mode::Hidden;
  f.transferFunctions["foc"] = constantTf(glm::dvec3(1.0), 0.0);  // only the slice is visible
  int onSlice = 0;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const Ray r = pixelRay(u.camera, n, n, x, y);
      if (!(std::fabs(r.origin.x) < 4.4 && std::fabs(r.origin.y) < 4.4)) continue;
      ++onSlice;
      const RayResult res = traceReferencePixel(snap(f), rs, n, n, x, y);
      EXPECT_EQ(res.alpha, 1.0) << "pixel " << x << "," << y
                                << " (focus back slice, lens back face)";
    }
  }
  EXPECT_GT(onSlice, 300);
}

// 10^4 saved sculpt poses (DESIGN.md section 4): overlapping boxes 2 mm wide whose centres step by
// 0.001 mm along x. Exact integer counts give one sculpt segment from the first entry to the last
// exit; a ray between two boxes' faces that coincide in a plane stays in the union.
TEST(StressRegions, TenThousandSculptPosesUniteExactly) {
  RegionGeometry g;
  for (int i = 0; i < 10000; ++i) {
    Solid s{SolidShape::Box, {}, glm::dvec3(2.0)};
    s.pose.position = {-5.0 + 0.001 * i, 0.0, 0.0};
    g.sculpt.push_back(s);
  }
  const Ray along{{-100.0, 0.0, 0.0}, {1.0, 0.0, 0.0}};
  const auto segs = segmentRay(g, along, 0.0, kInf);
  ASSERT_EQ(segs.size(), 3u);  // context, sculpt, context
  EXPECT_EQ(segs[1].region, Region::Sculpt);
  // Entry at x = -6, exit at x = -5 + 9.999 + 1 = 5.999: t = 94 and 105.999, a few ulps each.
  EXPECT_NEAR(segs[1].t0, 94.0, 1e-12);
  EXPECT_NEAR(segs[1].t1, 105.999, 1e-12);
  // Across the boxes through their shared top face plane z = 1 (closed solids: inside).
  const Ray face{{0.0, -100.0, 1.0}, {0.0, 1.0, 0.0}};
  const auto fs = segmentRay(g, face, 0.0, kInf);
  ASSERT_EQ(fs.size(), 3u);
  EXPECT_EQ(fs[1].region, Region::Sculpt);
  EXPECT_NEAR(fs[1].t1 - fs[1].t0, 2.0, 1e-12);
}
