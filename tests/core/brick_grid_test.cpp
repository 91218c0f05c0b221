// Brick min/max with apron and classification against opacity: exact answers on built volumes.
#include "renderer/core/brick_grid.h"

#include <gtest/gtest.h>

#include <cmath>

namespace lensroom {
namespace {

Volume makeVolume(glm::ivec3 dims, float fill) {
  Volume v;
  v.dims = dims;
  v.voxels.assign(v.voxelCount(), fill);
  v.updateRange();
  return v;
}

TEST(BrickGridTest, CountsRoundUp) {
  const BrickGrid g(makeVolume({17, 8, 1}, 0.0f));
  EXPECT_EQ(g.bricks(), glm::ivec3(3, 1, 1));
  EXPECT_EQ(g.brickCount(), 3u);
}

TEST(BrickGridTest, OneHotVoxelReachesItsBrickAndNeighboursThroughTheApron) {
  // 24^3 bricks 3x3x3; a single 5 at voxel (8, 12, 15): brick (1,1,1) owns it; voxel x=8 is also
  // the +1 apron of brick x=0; z=15 is the -1 apron of brick z=2 (which starts at 16).
  Volume v = makeVolume({24, 24, 24}, 1.0f);
  v.voxels[v.index(8, 12, 15)] = 5.0f;
  const BrickGrid g(v);
  for (int bz = 0; bz < 3; ++bz) {
    for (int by = 0; by < 3; ++by) {
      for (int bx = 0; bx < 3; ++bx) {
        const bool reached = (bx == 0 || bx == 1) && by == 1 && (bz == 1 || bz == 2);
        EXPECT_EQ(g.maxAt(bx, by, bz), reached ? 5.0f : 1.0f) << bx << by << bz;
        EXPECT_EQ(g.minAt(bx, by, bz), 1.0f);
      }
    }
  }
}

TEST(BrickGridTest, ApronCoversEveryTrilinearSampleInTheBrick) {
  // A ramp along x: a trilinear sample at x in [8, 16) reads voxels 8..16, so brick 1's range must
  // include voxel 16's value (and voxel 7's for rounding across the low face).
  Volume v = makeVolume({32, 2, 2}, 0.0f);
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 32; ++i) v.voxels[v.index(i, j, k)] = static_cast<float>(i);
  const BrickGrid g(v);
  EXPECT_EQ(g.minAt(0, 0, 0), 0.0f);  // clamped at the volume's face
  EXPECT_EQ(g.maxAt(0, 0, 0), 8.0f);
  EXPECT_EQ(g.minAt(1, 0, 0), 7.0f);
  EXPECT_EQ(g.maxAt(1, 0, 0), 16.0f);
  EXPECT_EQ(g.minAt(3, 0, 0), 23.0f);
  EXPECT_EQ(g.maxAt(3, 0, 0), 31.0f);  // clamped at the far face
}

TEST(BrickGridTest, PartialBricksAtTheFarFaceCoverOnlyExistingVoxels) {
  Volume v = makeVolume({10, 10, 10}, 2.0f);
  v.voxels[v.index(9, 9, 9)] = -3.0f;
  const BrickGrid g(v);
  ASSERT_EQ(g.bricks(), glm::ivec3(2, 2, 2));
  EXPECT_EQ(g.minAt(1, 1, 1), -3.0f);
  EXPECT_EQ(g.maxAt(1, 1, 1), 2.0f);
  EXPECT_EQ(g.minAt(0, 0, 0), 2.0f);  // voxel 9 is outside brick 0's apron (0..8)
}

TEST(OpacityTableTest, InterpolatesAndClamps) {
  const OpacityTable t{0.0f, 4.0f, {0.0f, 0.0f, 1.0f, 0.5f, 0.0f}};  // knots at 0,1,2,3,4
  EXPECT_FLOAT_EQ(t.at(-5.0f), 0.0f);
  EXPECT_FLOAT_EQ(t.at(1.5f), 0.5f);
  EXPECT_FLOAT_EQ(t.at(2.0f), 1.0f);
  EXPECT_FLOAT_EQ(t.at(3.5f), 0.25f);
  EXPECT_FLOAT_EQ(t.at(9.0f), 0.0f);
}

TEST(OpacityTableTest, MaxOverFindsInteriorKnotsAndEnds) {
  const OpacityTable t{0.0f, 4.0f, {0.0f, 0.0f, 1.0f, 0.5f, 0.0f}};
  EXPECT_FLOAT_EQ(t.maxOver(1.5f, 3.5f), 1.0f);   // the knot at 2 inside
  EXPECT_FLOAT_EQ(t.maxOver(2.5f, 3.9f), 0.75f);  // decreasing: the low end
  EXPECT_FLOAT_EQ(t.maxOver(0.0f, 1.0f), 0.0f);   // zero between the two zero knots
  EXPECT_FLOAT_EQ(t.maxOver(-10.0f, 0.5f), 0.0f);
  EXPECT_GT(t.maxOver(0.0f, 1.0001f), 0.0f);  // just past the knot where opacity rises
  EXPECT_FLOAT_EQ(t.maxOver(-10.0f, 10.0f), 1.0f);
}

TEST(BrickGridTest, ClassifiesEmptyBricksAgainstTheTable) {
  // Left half 0, right half 100; opacity zero below 50: only bricks that reach the right half
  // (including through the apron) contribute.
  Volume v = makeVolume({32, 8, 8}, 0.0f);
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 16; i < 32; ++i) v.voxels[v.index(i, j, k)] = 100.0f;
  const BrickGrid g(v);
  const OpacityTable t{0.0f, 100.0f, {0.0f, 0.0f, 1.0f}};
  const auto cls = g.classify(t);
  ASSERT_EQ(cls.size(), 4u);
  EXPECT_EQ(cls[0], 0);
  EXPECT_EQ(cls[1], 1);  // apron reaches voxel 16
  EXPECT_EQ(cls[2], 1);
  EXPECT_EQ(cls[3], 1);
  // An opacity that is zero above 50 hides the right half: brick 3 (voxels 23..31) is empty; brick
  // 2 (15..24) still holds a 0 and so does brick 1.
  const OpacityTable inv{0.0f, 100.0f, {1.0f, 0.0f, 0.0f}};
  const auto cls2 = g.classify(inv);
  EXPECT_EQ(cls2[0], 1);
  EXPECT_EQ(cls2[2], 1);
  EXPECT_EQ(cls2[3], 0);
}

TEST(BrickGridTest, ClassifiesThroughACallback) {
  Volume v = makeVolume({16, 16, 16}, 3.0f);
  const BrickGrid g(v);
  int calls = 0;
  const auto cls = g.classify([&](float, float hi) {
    ++calls;
    return hi > 10.0f;  // nothing above 10 is visible: every brick is empty
  });
  EXPECT_EQ(calls, 8);
  for (auto c : cls) EXPECT_EQ(c, 0);
  const auto all = g.classify([](float lo, float hi) { return lo == 3.0f && hi == 3.0f; });
  for (auto c : all) EXPECT_EQ(c, 1);
}

}  // namespace
}  // namespace lensroom
