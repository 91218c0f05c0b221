// Two datasets on different grids in one view: scenes/colin-registered-phantom-focus-context.json
// shows the Colin27 head (1 mm, axis-aligned) as context and the Shepp-Logan phantom, moved into
// the brain by a registration file (2.2 mm voxels, turned about two axes), inside the lens. The GL
// raycaster is held against the CPU reference at 96x96, and the registration must change the image
// (so the comparison is of the registered focus, not of a context alone).
#include <gtest/gtest.h>

#include <cmath>

#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"
#include "tests/gl/gl_compare.h"
#include "tests/gl/gl_fixture.h"

namespace lensroom::test {
namespace {

class RegisteredGridsGlTest : public GlRaycasterTest {};

TEST_F(RegisteredGridsGlTest, FocusOnAnotherGridMatchesTheReference) {
  const auto file = sourceDir() / "scenes/colin-registered-phantom-focus-context.json";
  Scene scene;
  try {
    scene = loadSceneFile(file);
  } catch (const std::exception& e) {
    // The context is data/default/ch2.nii.gz (deploy/prepare-data.sh).
    LENSROOM_SKIP_OR_FAIL_IN_CI("no scene data here: " << e.what());
  }
  const Dataset* head = scene.findDataset("head");
  const Dataset* phantom = scene.findDataset("phantom");
  ASSERT_TRUE(head && phantom);
  EXPECT_EQ(phantom->registrationFile, "registrations/shepp-logan-in-colin.json");
  // The grids differ: 1 mm axis-aligned against 2.2 mm turned voxels.
  const glm::dmat3 h(head->worldFromVoxel(0)), p(phantom->worldFromVoxel(0));
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(glm::length(h[a]), 1.0, 1e-9);
    EXPECT_NEAR(glm::length(p[a]), 2.2, 1e-5);
  }
  EXPECT_GT(std::fabs(p[0].y), 0.5) << "the phantom's i axis is turned away from world x";

  FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
  snap.viewport = {96, 96};
  RenderSettings settings;  // the default step (0.5 voxels of the finest dataset, the 1 mm head)
  // Floor 40 dB, as for every scene in scenes_gltest: the GL raycaster's float texture sampling
  // against the reference's double trilinear differs by rounding at sharp edges (real data measures
  // far above 40 dB), while a wrong grid (the phantom placed without its registration, or sampled
  // on the head's grid) costs 15-30 dB.
  const Comparison c =
      compareWithReference(*glr_, snap, settings, 40.0, "registered_grids_focus_context");

  // Without the registration the phantom sits at the origin at 1 mm: the lens shows another image.
  Scene unregistered = scene;
  for (auto& d : unregistered.datasets) {
    if (d.id == "phantom") d.registration = glm::dmat4(1.0);
  }
  FrameSnapshot moved = makeSnapshot(unregistered, unregistered.users.front().id);
  moved.viewport = snap.viewport;
  const RenderResult other = ReferenceRenderer().render(moved, settings);
  const ImageMetrics m = compareImages(other.image, c.reference.image);
  // The lens covers about a tenth of the view; a registration that changed nothing would differ
  // in no pixel.
  EXPECT_GT(m.differingPixels, 96u * 96u / 20u) << "the registration moves what the lens shows";
  EXPECT_LT(m.rgb.psnr, 30.0);
}

}  // namespace
}  // namespace lensroom::test
