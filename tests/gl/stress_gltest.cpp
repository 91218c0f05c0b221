// Stress suite on the GL raycaster (docs/stress.md): every tests/stress/*.json case against the CPU
// reference at the case's own viewport. A failing case writes actual, reference, diff and metrics
// (tests/gl/gl_compare.h).
#include <gtest/gtest.h>

#include <cstdlib>

#include "testkit/stress_cases.h"
#include "tests/gl/gl_compare.h"
#include "tests/gl/gl_fixture.h"

using namespace lensroom;

namespace {

// The project's GL floor (tests/gl/gl_raycaster_gltest.cpp), 40 dB for every case: a wrong region,
// slice or blend costs 15-30 dB, and one NaN pixel shown as 0 or 255 where the reference is not
// costs ~30 dB on a 32 x 32 image.
constexpr double kFloorDb = 40.0;

class StressGlTest : public test::GlTest {};

// All cases in one test: one context and one shader cache for the 25 frames (a process per case
// cost ten times the rendering). Each case is held as written, 0/1 phantoms included (integer data
// is filtered through R16, volume_texture.h; through R8 these measured 18-66 dB, and tf-spike 35.9
// dB even on data spanning the byte range). The failure message and the evidence directory
// (stress-gl-<case>) name the case.
TEST_F(StressGlTest, EveryCaseMatchesTheReferenceWithinItsFloor) {
  gl::GlRaycaster glr;
  const std::vector<std::string> names = stress::caseNames();
  ASSERT_GE(names.size(), 25u);
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    const Scene s = stress::loadCase(name, test::artifactDir("stress-volumes"));
    RenderSettings settings;
    settings.step = 0.5;
    const test::Comparison c = test::compareWithReference(glr, makeSnapshot(s, "main"), settings,
                                                          kFloorDb, "stress-gl-" + name);
    RecordProperty("psnr_" + name,
                   std::to_string(std::isfinite(c.metrics.rgb.psnr) ? c.metrics.rgb.psnr : 999.0));
  }
}

}  // namespace
