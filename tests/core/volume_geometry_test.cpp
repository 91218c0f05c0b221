// Orientation codes and world bounds on matrices with known answers.
#include <gtest/gtest.h>

#include "renderer/core/volume.h"

using namespace lensroom;

TEST(VolumeGeometry, OrientationCodes) {
  EXPECT_EQ(orientationCode(glm::dmat4(1.0)), "RAS");
  glm::dmat4 las(1.0);
  las[0][0] = -2;
  EXPECT_EQ(orientationCode(las), "LAS");
  // DICOM axial in RAS: i -> -x, j -> -y, k -> +z.
  glm::dmat4 lps(1.0);
  lps[0][0] = -0.5;
  lps[1][1] = -0.5;
  EXPECT_EQ(orientationCode(lps), "LPS");
  // Coronal: i -> +x, j -> -z, k -> +y.
  glm::dmat4 cor(0.0);
  cor[0] = {1, 0, 0, 0};
  cor[1] = {0, 0, -1, 0};
  cor[2] = {0, 1, 0, 0};
  cor[3] = {0, 0, 0, 1};
  EXPECT_EQ(orientationCode(cor), "RIA");
  glm::dmat4 degenerate(1.0);
  degenerate[1] = {1, 0, 0, 0};
  EXPECT_EQ(orientationCode(degenerate), "R?S");
}

TEST(VolumeGeometry, BoundsIncludeHalfVoxelAndFollowFlips) {
  Volume v;
  v.dims = {10, 20, 30};
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[0][0] = -2;  // i towards the left
  v.worldFromVoxel[3] = {100, 0, 0, 1};
  const WorldBounds b = worldBounds(v);
  // i edges -0.5 .. 9.5 map to x 101 .. 81.
  EXPECT_EQ(b.lo, glm::dvec3(81, -0.5, -0.5));
  EXPECT_EQ(b.hi, glm::dvec3(101, 19.5, 29.5));
  EXPECT_EQ(v.spacing(), glm::dvec3(2, 1, 1));
}
