// Every scene in scenes/ through the GL raycaster against the CPU reference at the same (default)
// step, at 64x64 so the whole set stays within the GL suite's minute on llvmpipe.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <vector>

#include "renderer/core/reference_renderer.h"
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
    // more texture-filter rounding of llvmpipe (8-bit weights on R8 data) at sharp edges, still
    // far above 40 dB, while a wrong region or mode costs 15-30 dB.
    // colin-inner-exploration was at 32.7 dB (speckle over the brain) until the shader took the
    // reference's sliver rule: slivers between the lens and coincident faces were each sampled
    // once; it now measures 78.6 dB. OPEN: fmri-focus-context-4d is the lowest, 40.1 dB (max 23
    // levels), just at the floor; not yet explained (docs/gl-raycaster.md).
    const double floorDb = 40.0;
    compareWithReference(glr, snap, settings, floorDb, "scene_" + f.stem().string());
    ++rendered;
  }
  if (rendered == 0 && !inCi()) GTEST_SKIP() << "no scene data here";
}

}  // namespace
}  // namespace lensroom::test
