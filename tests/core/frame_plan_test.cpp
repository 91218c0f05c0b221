// The frame plan both renderers draw from (renderer/core/frame_plan.h): what it refuses, the
// regions it resolves, and the two forms of each region's depth frame agreeing.
#include <gtest/gtest.h>

#include <cmath>

#include "renderer/core/frame_plan.h"
#include "renderer/core/phantoms.h"
#include "renderer/core/reference_renderer.h"

namespace lensroom::test {
namespace {

Scene twoUsers() {
  Scene s;
  Dataset d;
  d.id = "head";
  d.frames.push_back(std::make_shared<const Volume>(phantoms::sheppLogan(16)));
  s.datasets.push_back(d);
  TransferFunction tf;
  tf.colour = {{0.0, {1.0, 1.0, 1.0}}, {1.0, {1.0, 1.0, 1.0}}};
  tf.opacity = {{0.0, 0.0}, {1.0, 0.5}};
  s.transferFunctions["tf"] = tf;
  User a;
  a.id = "a";
  a.viewport = {40, 30};
  a.lens.solid.size = {10.0, 12.0, 20.0};
  a.lens.solid.pose.position = {1.0, 2.0, 3.0};
  a.lens.solid.pose.orientation = glm::normalize(glm::dquat(0.9, 0.1, 0.3, -0.2));
  for (auto& r : a.regions.assignment) r = {};
  a.regions[Region::Context].dataset = "head";
  a.regions[Region::Context].transferFunction = "tf";
  a.regions[Region::Focus].dataset = "head";
  a.regions[Region::Focus].transferFunction = "tf";
  a.regions[Region::Focus].mode = Mode::Slice;
  a.regions[Region::Trace].mode = Mode::Hidden;
  a.regions[Region::Sculpt].mode = Mode::Hidden;
  User b = a;
  b.id = "b";
  b.lens.solid.pose.position = {-4.0, 0.0, 1.0};
  a.showsLensesOf = {"b"};
  s.users = {a, b};
  return s;
}

TEST(FramePlan, RefusesWhatNoRendererCanDraw) {
  const Scene s = twoUsers();
  FrameSnapshot snap = makeSnapshot(s, "a");
  RenderSettings ok;
  EXPECT_NO_THROW(planFrame(snap, ok));
  RenderSettings badStep;
  badStep.step = std::nan("");
  EXPECT_THROW(planFrame(snap, badStep), std::invalid_argument);
  RenderSettings badScale;
  badScale.resolutionScale = 0.0;
  EXPECT_THROW(planFrame(snap, badScale), std::invalid_argument);
  FrameSnapshot nobody = snap;
  nobody.userId = "nobody";
  EXPECT_THROW(planFrame(nobody, ok), std::invalid_argument);
  FrameSnapshot empty;
  EXPECT_THROW(planFrame(empty, ok), std::invalid_argument);
}

TEST(FramePlan, ResolvesOwnRegionsThenShownLenses) {
  const Scene s = twoUsers();
  RenderSettings half;
  half.resolutionScale = 0.5;
  const FramePlan p = planFrame(makeSnapshot(s, "a"), half);
  EXPECT_EQ(p.width, 20);
  EXPECT_EQ(p.height, 15);
  ASSERT_EQ(p.shown.size(), 1u);
  ASSERT_EQ(p.region.size(), 5u);
  EXPECT_EQ(p.region[static_cast<int>(Region::Focus)].assignment.mode, Mode::Slice);
  EXPECT_NE(p.region[static_cast<int>(Region::Focus)].dataset, nullptr);
  EXPECT_EQ(p.region[static_cast<int>(Region::Trace)].dataset, nullptr) << "hidden: no data";
  EXPECT_EQ(p.region[4].frame.localFromWorld, DepthFrame::ofSolid(p.shown[0].solid).localFromWorld)
      << "a shown lens measures along its owner's lens";
}

// depthOf() (the reference's arithmetic) and plane() (a shader's) are one frame.
TEST(FramePlan, DepthFramesAgreeInBothForms) {
  const Scene s = twoUsers();
  const FramePlan p = planFrame(makeSnapshot(s, "a"), {});
  for (const PlannedRegion& r : p.region) {
    for (const glm::dvec3 x : {glm::dvec3(0.0), glm::dvec3(5.0, -3.0, 7.0), glm::dvec3(-9, 4, 2)}) {
      const glm::dvec4 q = r.frame.plane();
      EXPECT_NEAR(r.frame.depthOf(x), glm::dot(glm::dvec3(q), x) + q.w, 1e-12);
    }
  }
  // The lens frame runs from its back face (depth 0) to its front face (depth 1).
  const Solid& lens = p.user->lens.solid;
  const DepthFrame f = DepthFrame::ofSolid(lens);
  EXPECT_NEAR(f.depthOf(lens.pose.position - 0.5 * lens.size.z * lens.pose.axis(2)), 0.0, 1e-12);
  EXPECT_NEAR(f.depthOf(lens.pose.position + 0.5 * lens.size.z * lens.pose.axis(2)), 1.0, 1e-12);
  // The context's grid frame puts voxel centre k at depth (k + 0.5) / dims.z.
  const DepthFrame& g = p.region[static_cast<int>(Region::Context)].frame;
  const Dataset& d = s.datasets[0];
  const glm::dvec3 k3 = transformPoint(d.worldFromVoxel(0), glm::dvec3(4.0, 5.0, 3.0));
  EXPECT_NEAR(g.depthOf(k3), 3.5 / 16.0, 1e-12);
  // planeT: the ray along the lens axis crosses depth 0.25 a quarter of the way through.
  const Ray ray{lens.pose.position - lens.size.z * lens.pose.axis(2), lens.pose.axis(2)};
  EXPECT_NEAR(f.planeT(ray, 0.25), 0.5 * lens.size.z + 0.25 * lens.size.z, 1e-9);
}

}  // namespace
}  // namespace lensroom::test
