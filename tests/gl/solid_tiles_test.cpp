// Screen-tile binning of solids (renderer/gl/solid_tiles.h) is conservative: for every pixel whose
// ray (camera.h pixelRay(), the reference's rays) meets a solid at t >= 0, that solid is in the
// pixel's tile. Pure CPU: no GL context.
#include <gtest/gtest.h>

#include <cmath>

#include "renderer/gl/solid_tiles.h"

namespace lensroom::test {
namespace {

std::vector<Solid> someSolids() {
  std::vector<Solid> v;
  for (int i = 0; i < 60; ++i) {
    Solid s;
    s.shape = static_cast<SolidShape>(i % 3);
    s.size = {2.0 + (i % 7), 3.0 + (i % 5), 1.0 + (i % 4) * 3.0};
    // A deterministic scatter through +-40 mm, with a few large and a few around the eye.
    s.pose.position = {-40.0 + std::fmod(i * 13.7, 80.0), -40.0 + std::fmod(i * 7.3, 80.0),
                       -40.0 + std::fmod(i * 5.9, 80.0)};
    s.pose.orientation =
        glm::normalize(glm::dquat(1.0, 0.2 * (i % 5), -0.1 * (i % 3), 0.3 * (i % 2)));
    if (i % 17 == 0) s.size *= 8.0;
    v.push_back(s);
  }
  return v;
}

void expectConservative(const Camera& cam, int w, int h, const std::vector<Solid>& solids) {
  const gl::SolidTiles tiles = gl::binSolids(solids, cam, w, h, 16);
  ASSERT_EQ(tiles.tilesX, (w + 15) / 16);
  ASSERT_EQ(tiles.tilesY, (h + 15) / 16);
  int hits = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Ray r = pixelRay(cam, w, h, x, y);
      const int glY = h - 1 - y;  // GL rows count from the bottom
      const std::size_t t = static_cast<std::size_t>((glY / 16) * tiles.tilesX + x / 16);
      const std::uint32_t off = tiles.data[2 * t], n = tiles.data[2 * t + 1];
      for (std::size_t s = 0; s < solids.size(); ++s) {
        const Interval in = intersectSolid(solids[s], r);
        if (!(in.t1 >= 0.0 && in.t1 >= in.t0)) continue;
        ++hits;
        bool listed = false;
        for (std::uint32_t k = 0; k < n; ++k) listed |= tiles.data[off + k] == s;
        ASSERT_TRUE(listed) << "solid " << s << " meets pixel " << x << "," << y
                            << " but is not in its tile";
      }
    }
  }
  EXPECT_GT(hits, 0);  // the scene is not empty from this camera
}

TEST(SolidTiles, EveryHitSolidIsInItsPixelsTile) {
  const std::vector<Solid> solids = someSolids();
  Camera outside;
  outside.eye = {30.0, -150.0, 40.0};
  outside.fovYDegrees = 35.0;
  expectConservative(outside, 80, 56, solids);
  Camera inside;  // among the solids: some straddle the eye plane and go to every tile
  inside.eye = {0.0, -5.0, 2.0};
  inside.target = {10.0, 30.0, -5.0};
  inside.fovYDegrees = 90.0;
  expectConservative(inside, 48, 64, solids);
  Camera ortho;
  ortho.projection = Projection::Orthographic;
  ortho.orthoHeightMm = 90.0;
  ortho.eye = {0.0, -200.0, 0.0};
  expectConservative(ortho, 64, 64, solids);
}

TEST(SolidTiles, OrderIsKeptAndOffScreenSolidsAreInNoTile) {
  std::vector<Solid> solids = someSolids();
  Solid behind;  // entirely behind an orthographic camera's view rectangle, far to the side
  behind.size = glm::dvec3(1.0);
  behind.pose.position = {500.0, 0.0, 0.0};
  solids.push_back(behind);
  Camera ortho;
  ortho.projection = Projection::Orthographic;
  ortho.orthoHeightMm = 90.0;
  ortho.eye = {0.0, -200.0, 0.0};
  const gl::SolidTiles tiles = gl::binSolids(solids, ortho, 64, 64, 16);
  for (int t = 0; t < tiles.tilesX * tiles.tilesY; ++t) {
    const std::uint32_t off = tiles.data[2 * t], n = tiles.data[2 * t + 1];
    for (std::uint32_t k = 0; k + 1 < n; ++k)
      EXPECT_LT(tiles.data[off + k], tiles.data[off + k + 1]);
    for (std::uint32_t k = 0; k < n; ++k) EXPECT_NE(tiles.data[off + k], solids.size() - 1);
  }
}

TEST(SolidTiles, TooManyEntriesFallBackToOneTile) {
  // 70000 solids around an eye inside all of them: every one is in every tile of a 256 px image
  // (256 tiles), over kMaxTileEntries, so one tile holds them all.
  std::vector<Solid> solids(70000);
  for (Solid& s : solids) s.size = glm::dvec3(100.0);
  Camera cam;
  cam.eye = {0.0, -10.0, 0.0};
  const gl::SolidTiles tiles = gl::binSolids(solids, cam, 256, 256, 16);
  EXPECT_EQ(tiles.tilesX * tiles.tilesY, 1);
  EXPECT_EQ(tiles.data[1], solids.size());
  EXPECT_LE(tiles.data.size(), 2 + solids.size());
}

}  // namespace
}  // namespace lensroom::test
