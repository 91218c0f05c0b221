// Every scene in scenes/ through the GL raycaster against the CPU reference at the same (default)
// step, at 64x64 so the whole set stays within the GL suite's minute on llvmpipe.
// Each scene also holds its region mask against segmentRay() (expectRegionMasksAgree).
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "renderer/core/reference_renderer.h"
#include "renderer/core/region_mask.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"
#include "tests/gl/gl_compare.h"
#include "tests/gl/gl_fixture.h"

namespace lensroom::test {
namespace {

// The scenes/ files by name ("default" for scenes/default.json).
std::vector<std::string> sceneNames() {
  std::vector<std::string> out;
  std::error_code ec;  // no scenes/ (a wrong working directory) is the list test's failure
  for (const auto& e : std::filesystem::directory_iterator(sourceDir() / "scenes", ec)) {
    if (e.path().extension() == ".json") out.push_back(e.path().stem().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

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
        ADD_FAILURE() << "region mask at (" << x << ", " << y << "): GL " << int(g)
                      << ", segmentRay " << int(cpu.at(x, y));
      }
    }
  }
  EXPECT_EQ(wrong, 0) << wrong << " of " << interior << " pixels away from mask edges differ";
  EXPECT_GT(interior, w * h / 2) << "too few pixels away from edges for the check to mean much";
  return lens;
}

// One test per scene file, so ctest runs them in parallel.
class EverySceneGlTest : public GlTest, public ::testing::WithParamInterface<std::string> {};

TEST_P(EverySceneGlTest, MatchesTheReference) {
  const std::filesystem::path f = sourceDir() / "scenes" / (GetParam() + ".json");
  Scene scene;
  try {
    scene = loadSceneFile(f);
  } catch (const std::exception& e) {
    // Scene data lives outside the repository (../data); without it the scene cannot render.
    if (inCi()) FAIL() << e.what();
    GTEST_SKIP() << "no scene data here: " << e.what();
  }
  gl::GlRaycaster glr;
  FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
  snap.viewport = {64, 64};
  RenderSettings settings;  // the default step (0.5 voxels of the finest dataset)
  // Floor 40 dB: the constructed scenes of gl_raycaster_gltest measure 68-87 dB; real data adds
  // more texture-filter rounding of llvmpipe at sharp edges, still far above 40 dB, while a
  // wrong region or mode costs 15-30 dB.
  const double floorDb = 40.0;
  compareWithReference(glr, snap, settings, floorDb, "scene_" + f.stem().string());
  const int lensPixels = expectRegionMasksAgree(glr, snap);
  if (f.stem() == "default") {
    EXPECT_GT(lensPixels, 100) << "the default view shows its lens";
  }
}

// A test name from the scene's file name ("fmri-focus-context-4d" -> "fmri_focus_context_4d").
std::string sceneTestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(Scenes, EverySceneGlTest, ::testing::ValuesIn(sceneNames()),
                         sceneTestName);

TEST(ScenesList, HoldsTheDefaultScene) {
  const auto names = sceneNames();
  EXPECT_TRUE(std::find(names.begin(), names.end(), "default") != names.end());
}

}  // namespace
}  // namespace lensroom::test
