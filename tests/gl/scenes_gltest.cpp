// Every scene in scenes/ through the GL raycaster against the CPU reference at the same (default)
// step, at 64x64 so the whole set stays within the GL suite's minute on llvmpipe.
// Each scene also holds its region mask against segmentRay() (expectRegionMasksAgree).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <vector>

#include "renderer/core/reference_renderer.h"
#include "renderer/core/region_mask.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"
#include "tests/gl/gl_compare.h"
#include "tests/gl/gl_fixture.h"

namespace lensroom::test {
namespace {

std::vector<std::filesystem::path> sceneFiles() {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(sourceDir() / "scenes")) {
    if (e.path().extension() == ".json") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

class ScenesGlTest : public GlTest {};

// The regions each pixel's ray meets in the shader's segmentation (GlOptions::regionMask) against
// renderer/core segmentRay() (region_mask.h), at every pixel whose 3x3 neighbourhood holds one
// mask value (at an edge a float and a double segmentation may disagree by a pixel). Returns the
// number of pixels whose ray meets a region other than the context.
int expectRegionMasksAgree(gl::GlRaycaster& glr, const FrameSnapshot& snap) {
  const int w = snap.viewport.width, h = snap.viewport.height;
  const RegionMask cpu = regionMask(snap, w, h);
  glr.options().regionMask = true;
  const Image gpu = glr.render(snap, {}).image;
  glr.options().regionMask = false;
  int interior = 0, wrong = 0, lens = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if ((cpu.at(x, y) & ~1u) != 0) ++lens;
      if (!awayFromEdges(cpu, x, y)) continue;
      ++interior;
      const std::uint8_t g = gpu.rgba[(static_cast<std::size_t>(y) * w + x) * 4];
      if (g != cpu.at(x, y) && ++wrong <= 3) {
        ADD_FAILURE() << "region mask at (" << x << ", " << y << "): GL " << int(g) << ", segmentRay "
                      << int(cpu.at(x, y));
      }
    }
  }
  EXPECT_EQ(wrong, 0) << wrong << " of " << interior << " pixels away from mask edges differ";
  EXPECT_GT(interior, w * h / 2) << "too few pixels away from edges for the check to mean much";
  return lens;
}

TEST_F(ScenesGlTest, EverySceneMatchesTheReference) {
  const auto files = sceneFiles();
  ASSERT_FALSE(files.empty());
  gl::GlRaycaster glr;
  int rendered = 0;
  for (const auto& f : files) {
    SCOPED_TRACE(f.filename().string());
    Scene scene;
    try {
      scene = loadSceneFile(f);
    } catch (const std::exception& e) {
      // Scene data lives outside the repository (../data); without it the scene cannot render.
      if (inCi()) ADD_FAILURE() << e.what();
      continue;
    }
    FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
    snap.viewport = {64, 64};
    RenderSettings settings;  // the default step (0.5 voxels of the finest dataset)
    // Floor 40 dB: the constructed scenes of gl_raycaster_gltest measure 68-87 dB; real data adds
    // more texture-filter rounding of llvmpipe at sharp edges, still far above 40 dB, while a
    // wrong region or mode costs 15-30 dB.
    // colin-inner-exploration was at 32.7 dB (speckle over the brain) until the shader took the
    // reference's sliver rule: slivers between the lens and coincident faces were each sampled
    // once; it now measures 78.6 dB. fmri-focus-context-4d was at 40.1 dB (3 slices: a third of
    // each ray in the outer half voxel, where the shading texel's gradient was off) until the
    // shader corrected it; it now matches exactly at this size.
    const double floorDb = 40.0;
    compareWithReference(glr, snap, settings, floorDb, "scene_" + f.stem().string());
    const int lensPixels = expectRegionMasksAgree(glr, snap);
    if (f.stem() == "default") {
      EXPECT_GT(lensPixels, 100) << "the default view shows its lens";
    }
    ++rendered;
  }
  if (rendered == 0 && !inCi()) GTEST_SKIP() << "no scene data here";
}

}  // namespace
}  // namespace lensroom::test
