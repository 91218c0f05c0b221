// Sculpting under stress on the GL raycaster, against the CPU reference's exact union
// (tests/gl/sculpt_cases.h, docs/sculpting.md): 1, 40 and 1000 saved poses (nested, coincident,
// touching, faces on the rays of pixel centres, a lattice), seen from outside, orthographically
// along lens faces, and from a camera inside the carved region; and a ray crossing 40 disjoint
// pieces, more than one pass of the shader holds (MAX_UNION). Mask images of 64 px: each pixel
// measures the length of its ray inside the union, so a wrongly classified stretch shows.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "testkit/sculpt_cases.h"
#include "tests/gl/gl_fixture.h"

namespace lensroom::test {
namespace {

namespace sc = sculpt_cases;
constexpr int kSize = 64;

class SculptGlTest : public GlRaycasterTest {
 protected:
  Image renderGl(Scene s, SculptMethod m) {
    s.sculpt.method = m;
    return glr_->render(makeSnapshot(s, "main"), sc::maskSettings()).image;
  }
  Image renderRef(Scene s, const std::vector<Solid>& saved) {
    s.sculpt.saved = saved;
    if (saved.empty()) {  // no sculpt region: black
      Image im(kSize, kSize);
      for (std::size_t i = 3; i < im.rgba.size(); i += 4) im.rgba[i] = 255;
      return im;
    }
    return ref_.render(makeSnapshot(s, "main"), sc::maskSettings()).image;
  }

  // Exact: no misclassified pixel away from the one-pixel edge band. Field: none outside its
  // stated bound (the reference's unions of the solids shrunk and grown by SculptField::boundMm:
  // the poses are cubes, balls and round cylinders, whose offsets are exact).
  void checkMethods(const Scene& mask, const std::string& what) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<Solid>& saved = mask.sculpt.saved;
    const Image truth = renderRef(mask, saved);
    const auto t1 = std::chrono::steady_clock::now();
    const int exact = sc::misclassified(renderGl(mask, SculptMethod::Exact), truth, truth);
    EXPECT_EQ(exact, 0) << what << ": exact method";
    const double bound = gl::SculptField::boundMm(mask.datasets[0].frames[0]->spacing());
    const auto t2 = std::chrono::steady_clock::now();
    const Image field = renderGl(mask, SculptMethod::Field);
    const auto t3 = std::chrono::steady_clock::now();
    const int fieldBad = sc::misclassified(field, truth, truth);
    const int fieldOut = sc::misclassified(field, renderRef(mask, sc::offsetSolids(saved, -bound)),
                                           renderRef(mask, sc::offsetSolids(saved, bound)));
    EXPECT_EQ(fieldOut, 0) << what << ": field method beyond " << bound << " mm";
    const auto ms = [](auto a, auto b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    std::printf(
        "%s: exact %d misclassified; field %d misclassified, %d beyond %.2f mm (ms: ref %.0f, "
        "exact %.0f, field %.0f)\n",
        what.c_str(), exact, fieldBad, fieldOut, bound, ms(t0, t1), ms(t1, t2), ms(t2, t3));
  }

  ReferenceRenderer ref_;
};

TEST_F(SculptGlTest, StressPosesInEveryViewAt1And40And1000) {
  for (int n : {1, 40, 1000}) {
    for (sc::View v : {sc::View::Outside, sc::View::Grazing, sc::View::Inside}) {
      Scene s = sc::maskScene(sc::headScene(kSize));
      sc::setView(s, v);
      s.sculpt.saved = sc::poses(n, kSize);
      checkMethods(s, std::to_string(n) + " poses, " + sc::viewName(v));
    }
  }
}

TEST_F(SculptGlTest, CameraInsideTheCarvedRegionSeesItsExit) {
  // With one saved pose around the camera every ray starts inside the union: the length is that
  // of the ray's exit from the box, and a pixel is never black.
  Scene s = sc::maskScene(sc::headScene(kSize));
  sc::setView(s, sc::View::Inside);
  s.sculpt.saved = sc::poses(1, kSize);
  const Image truth = renderRef(s, s.sculpt.saved);
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) ASSERT_GT(truth.pixel(x, y)[0], 0) << x << "," << y;
  }
  checkMethods(s, "camera inside");
}

TEST_F(SculptGlTest, MorePiecesAlongARayThanOnePassHolds) {
  // 40 discs 0.7 mm thick, 1.5 mm apart along the grazing view's rays: the rays through them cross
  // 40 disjoint pieces of the union, more than MAX_UNION (4). The exact method runs further passes
  // and must see every gap (a merged gap would add up to 0.8 mm per disc to the length).
  Scene s = sc::maskScene(sc::headScene(kSize));
  sc::setView(s, sc::View::Grazing);
  for (int i = 0; i < 40; ++i) {
    Solid d;
    d.shape = SolidShape::Cylinder;
    d.size = {16.0, 16.0, 0.7};
    d.pose.position = {3.0, -29.0 + 1.5 * i, -2.0};
    d.pose.orientation = quaternionLookAlong(glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1));
    s.sculpt.saved.push_back(d);
  }
  // The same pose saved twice at the end (coincident) must change nothing.
  s.sculpt.saved.push_back(s.sculpt.saved.back());
  checkMethods(s, "40 discs along the rays");
}

}  // namespace
}  // namespace lensroom::test
