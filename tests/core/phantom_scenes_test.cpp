// Phantoms: each fact below is a closed form of the construction documented in phantoms.h.
#include <gtest/gtest.h>

#include <cmath>

#include "renderer/core/io/load.h"
#include "renderer/core/io/nifti_write.h"
#include "renderer/core/phantoms.h"
#include "tests/core/io_test_writers.h"

using namespace lensroom;

TEST(Phantoms, GapCubesHaveATwentyFiveVoxelGapAndATouchingPair) {
  const Volume v = phantoms::gapCubes();
  EXPECT_EQ(v.dims, glm::ivec3(128));
  // Pair A at column (i, j) = (31, 63): cube k 27..50, gap 51..75 (25 voxels), cube 76..99.
  int gap = 0, inGap = 0;
  for (int k = 0; k < 128; ++k) {
    const bool filled = v.at(31, 63, k) > 0;
    if (k >= 27 && k < 100 && !filled) ++gap;
    if (k >= 51 && k <= 75) inGap += filled;
  }
  EXPECT_EQ(gap, 25);
  EXPECT_EQ(inGap, 0);
  // Pair B at (95, 63): one solid run k 40..87 (48 = 2 x 24 voxels), no gap.
  int run = 0;
  for (int k = 0; k < 128; ++k) run += v.at(95, 63, k) > 0;
  EXPECT_EQ(run, 48);
  double filled = 0;
  for (float x : v.voxels) filled += x > 0;
  EXPECT_EQ(filled, 4.0 * 24 * 24 * 24);
}

TEST(Phantoms, DistractorsAreDeterministicAndOnOnePlane) {
  const Volume a = phantoms::distractors(), b = phantoms::distractors();
  EXPECT_EQ(a.voxels, b.voxels);
  int large = 0, red = 0, blue = 0;
  for (int k = 0; k < 128; ++k)
    for (int j = 0; j < 128; ++j)
      for (int i = 0; i < 128; ++i) {
        const float x = a.at(i, j, k);
        if (x == 0) continue;
        // Every object is centred on k = 64 and at most 16 voxels tall.
        EXPECT_LE(std::abs(k - 64), 8) << i << "," << j << "," << k;
        large += x >= 200;
        red += x == 100;
        blue += x == 150;
      }
  // 3 cubes of 16^3 plus 3 balls of radius 8 about integer centres (2109 lattice points each,
  // counted in Python: integer x, y, z with x*x + y*y + z*z <= 64).
  EXPECT_EQ(large, 3 * 4096 + 3 * 2109);
  EXPECT_GT(red, 0);
  EXPECT_GT(blue, 0);
}

TEST(Phantoms, SculptEntryCubeOnTheSurfaceTargetInside) {
  const Volume v = phantoms::sculpt();
  // Walk from the anterior side (+j) down the column i = 64, k = 64.
  int firstWhite = -1, tissueAfter = 0, secondWhite = -1;
  for (int j = 127; j >= 0; --j) {
    const float x = v.at(64, j, 64);
    if (x == 255 && firstWhite < 0) firstWhite = j;
    if (firstWhite >= 0 && secondWhite < 0 && x != 255 && x > 0) ++tissueAfter;
    if (firstWhite >= 0 && tissueAfter > 0 && x == 255 && secondWhite < 0) secondWhite = j;
  }
  // Surface at floor(63.5 + 48) = 111: the entry cube is the first thing hit, then 28 voxels of
  // tissue, then the target.
  EXPECT_EQ(firstWhite, 111);
  EXPECT_EQ(tissueAfter, 28);
  EXPECT_EQ(secondWhite, 111 - 6 - 28);
}

TEST(Phantoms, SheppLoganValuesAtKnownPoints) {
  const Volume v = phantoms::sheppLogan(129);  // odd size: voxel 64 is exactly the centre
  // Centre: inside ellipsoids 1 (+1) and 2 (-0.8) only: 0.2.
  EXPECT_NEAR(v.at(64, 64, 64), 0.2f, 1e-6);  // float of a double sum
  // Outside the head: 0. Skull rim (x = 0.68, inside 1 but not 2): 1.
  EXPECT_EQ(v.at(0, 64, 64), 0.0f);
  EXPECT_NEAR(v.at(64 + static_cast<int>(std::lround(0.68 * 64)), 64, 64), 1.0f, 1e-6);
  // Ellipsoid 5 centre (0, 0.35, -0.15): 1 - 0.8 + 0.1 = 0.3.
  EXPECT_NEAR(v.at(64, 64 + static_cast<int>(std::lround(0.35 * 64)),
                   64 - static_cast<int>(std::lround(0.15 * 64))),
              0.3f, 1e-6);
  EXPECT_GE(v.minValue, 0.0f);
  EXPECT_NEAR(v.maxValue, 1.0f, 1e-6);
}

TEST(Phantoms, SlabAndSphereCounts) {
  const Volume s = phantoms::slab();
  double sum = 0;
  for (float x : s.voxels) sum += x;
  EXPECT_EQ(sum, 64.0 * 64 * 32);
  EXPECT_EQ(s.at(5, 5, 15), 0.0f);
  EXPECT_EQ(s.at(5, 5, 16), 1.0f);
  EXPECT_EQ(s.at(5, 5, 47), 1.0f);
  EXPECT_EQ(s.at(5, 5, 48), 0.0f);
  const Volume b = phantoms::sphere();
  double count = 0;
  for (float x : b.voxels) count += x;
  // Lattice points in a ball of radius 24 about a half-integer centre: the volume 4/3 pi r^3 =
  // 57906 to within the surface error (~r^2, under 1 %).
  EXPECT_NEAR(count, 4.0 / 3.0 * M_PI * 24 * 24 * 24, 0.01 * 57906);
  // Centred on the world origin.
  const glm::dvec3 c(b.worldFromVoxel * glm::dvec4(31.5, 31.5, 31.5, 1));
  EXPECT_EQ(c, glm::dvec3(0));
}

TEST(Phantoms, WrittenNiftiReadsBackExactly) {
  const auto dir = test::scratchDir("phantom-write");
  for (const std::string name : {"gap-cubes", "shepp-logan"}) {
    const Volume v = phantoms::make(name, 32);
    const auto p = dir / (name + ".nii.gz");
    writeNifti(v, p);
    const Volume r = loadVolume(p).frames[0];
    EXPECT_EQ(r.dims, v.dims);
    EXPECT_EQ(r.voxels, v.voxels);
    EXPECT_EQ(r.storedType, name == "gap-cubes" ? VoxelType::UInt8 : VoxelType::Float32);
    // The sform is stored as float32: the centring offset -15.5 and unit axes are exact.
    EXPECT_EQ(r.worldFromVoxel, v.worldFromVoxel);
  }
  EXPECT_THROW(phantoms::make("no-such"), std::invalid_argument);
  std::filesystem::remove_all(dir);
}
