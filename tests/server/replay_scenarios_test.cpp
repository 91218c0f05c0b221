// Replays of the recorded journals under tests/journals/ (written by journal_util.h's ScriptWriter;
// LENSROOM_WRITE_JOURNALS=1 rewrites them): each is checked for determinism, for frames that equal
// the CPU reference's rendering of a scene built by hand, and for facts about the session state.
#include <gtest/gtest.h>

#include "renderer/core/reference_renderer.h"
#include "server/replay.h"
#include "tests/server/journal_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;

fs::path journalOf(const std::string& name) {
  return journalsDir() / (name + ".lrj");
}

// The committed journals are what the writer writes today (byte for byte), so they never drift.
TEST(ReplayScenarios, CommittedJournalsMatchTheirScripts) {
  const auto dir = tempDir("jscripts");
  const bool rewrite = std::getenv("LENSROOM_WRITE_JOURNALS") != nullptr;
  for (const auto& s : scenarios()) {
    const fs::path p = rewrite ? journalOf(s.name) : dir / (std::string(s.name) + ".lrj");
    {
      ScriptWriter w(p);
      s.write(w);
    }
    if (!rewrite) {
      EXPECT_EQ(readBytes(p), readBytes(journalOf(s.name))) << s.name << " differs from its script";
    }
  }
}

TEST(ReplayScenarios, TwoReplaysGiveIdenticalImages) {
  for (const auto& s : scenarios()) {
    server::ReplayOptions o;
    o.everyUs = 250'000;
    const auto a = server::replayJournal(journalOf(s.name), o);
    const auto b = server::replayJournal(journalOf(s.name), o);
    ASSERT_EQ(a.frames.size(), b.frames.size()) << s.name;
    ASSERT_GT(a.frames.size(), 3u) << s.name;
    for (std::size_t i = 0; i < a.frames.size(); ++i) {
      EXPECT_EQ(a.frames[i].timeUs, b.frames[i].timeUs);
      EXPECT_EQ(a.frames[i].image.rgba, b.frames[i].image.rgba) << s.name << " frame " << i;
    }
    EXPECT_FALSE(a.tailError);
  }
}

// The frame of `view` at `t` from a replay.
const server::ReplayFrame& frameAt(const server::ReplayResult& r, const std::string& view,
                                   TimeUs t) {
  for (const auto& f : r.frames) {
    if (f.viewName == view && f.timeUs == t) return f;
  }
  throw std::runtime_error("no frame of " + view + " at " + std::to_string(t));
}

// The reference rendering of a scene built by hand from the journal's scene (not through the
// session), for `user` at time t.
Image referenceOf(Scene scene, const std::string& user, TimeUs t) {
  scene.nowUs = t;
  FrameSnapshot snap = makeSnapshot(scene, user);
  snap.timeUs = t;
  RenderSettings rs;
  rs.step = journalConfig().step;
  return ReferenceRenderer().render(snap, rs).image;
}

Scene sessionScene() {
  return server::sessionForConfig(journalConfig(), journalScene()).scene();
}

TEST(ReplayScenarios, MeetingRadiologistDrivesTheSurgeonsLens) {
  const auto r = server::replayJournal(journalOf("meeting"));
  const auto& s = *r.session;
  EXPECT_EQ(s.controllerOf("sur"), std::optional<std::string>("rad"));
  EXPECT_TRUE(s.depthOnly("sur"));
  const auto state = s.stateJson(r.endUs);
  EXPECT_EQ(state["users"][1]["regions"]["focus"]["mode"], "slice");
  // copy_lens ("start where I am") of the radiologist's lens, moved to x = -2, onto the surgeon's
  // lens, which the radiologist locked to depth only: the copy is a move like any other, so the
  // surgeon's lens slides along its own axis to the radiologist's depth, and nowhere else.
  const Solid& sur = s.scene().findUser("sur")->lens.solid;
  const Solid& rad = s.scene().findUser("rad")->lens.solid;
  EXPECT_EQ(rad.pose.position, glm::dvec3(-2, 0, 0));
  const auto locked =
      server::sessionAt(server::readJournal(journalOf("meeting")), 700'000);  // before the copy
  const Pose& surLocked = locked->scene().findUser("sur")->lens.solid.pose;
  const glm::dvec3 surAxis = surLocked.axis(2);
  const glm::dvec3 moved = sur.pose.position - surLocked.position;
  EXPECT_NEAR(glm::length(moved - glm::dot(moved, surAxis) * surAxis), 0.0,
              1e-12);  // along the axis only
  EXPECT_NEAR(glm::dot(sur.pose.position - rad.pose.position, surAxis), 0.0,
              1e-12);  // at the radiologist's depth
  EXPECT_EQ(sur.pose.orientation, surLocked.orientation);

  // Before the copy, the depth-only nudge moved the surgeon's lens 3 mm along its axis (world z
  // for the identity orientation) and nothing else: the frame then is the reference rendering
  // of the starting scene with only that lens moved (and its trace).
  const auto at500 = server::sessionAt(server::readJournal(journalOf("meeting")), 500'000);
  Scene hand = sessionScene();
  User& h = *hand.findUser("sur");
  const Solid start = h.lens.solid;
  const glm::dvec3 axis = start.pose.orientation * glm::dvec3(0, 0, 1);
  const User& then = *at500->scene().findUser("sur");
  EXPECT_NEAR(glm::length(then.lens.solid.pose.position - (start.pose.position + 3.0 * axis)), 0.0,
              1e-12);
  EXPECT_EQ(then.lens.solid.pose.orientation, start.pose.orientation);
  h = then;  // the histories and locks as they were then, the lens where the facts above put it
  h.lens.solid.pose.position = start.pose.position + 3.0 * axis;
  EXPECT_EQ(frameAt(r, "sur", 500'000).image.rgba, referenceOf(hand, "sur", 500'000).rgba);
}

TEST(ReplayScenarios, SubvolumeScrollsThenShrinksToTheCurrentSlice) {
  server::ReplayOptions o;
  o.at = {3'000'000, 10'000'000};  // long after scrolling stopped (span 2 s by default)
  const auto r = server::replayJournal(journalOf("subvolume"), o);
  const User& u = *r.session->scene().findUser("rad");
  const auto during = u.sliceHistory.subvolume(700'000);
  ASSERT_TRUE(during);
  EXPECT_NEAR(during->first, 0.2, 1e-12);  // the oldest entry within the span
  EXPECT_NEAR(during->second, 0.7, 1e-12);
  const auto after = u.sliceHistory.subvolume(10'000'000);
  ASSERT_TRUE(after);
  EXPECT_EQ(after->first, after->second);  // shrunk to the single current slice
  EXPECT_NEAR(after->second, 0.7, 1e-12);
  EXPECT_FALSE(r.session->animating(1, 10'000'000));
  // The shrink is visible, and once shrunk the image no longer changes.
  EXPECT_NE(frameAt(r, "rad", 700'000).image.rgba, frameAt(r, "rad", 3'000'000).image.rgba);
  EXPECT_EQ(frameAt(r, "rad", 3'000'000).image.rgba, frameAt(r, "rad", 10'000'000).image.rgba);
}

TEST(ReplayScenarios, TraceFollowsTheLensAndFadesOut) {
  server::ReplayOptions o;
  o.at = {5'000'000};
  const auto r = server::replayJournal(journalOf("trace"), o);
  const User& u = *r.session->scene().findUser("rad");
  EXPECT_GT(u.lensHistory.tracePoses(1'200'000).size(), 5u);  // 1 s of poses at 10 per second
  EXPECT_TRUE(u.lensHistory.tracePoses(5'000'000).empty());   // gone 1 s after the last pose...
  EXPECT_EQ(u.lensHistory.tracePoses(5'000'000).size(), 0u);
  // ...so the frame then is the plain focus + context image with the lens where it stopped.
  Scene hand = sessionScene();
  const User& replayed = *r.session->scene().findUser("rad");
  User& h = *hand.findUser("rad");
  h.regions = replayed.regions;  // the preset's assignments and its probe lens's shape and size
  h.lens.solid.shape = replayed.lens.solid.shape;
  h.lens.solid.size = replayed.lens.solid.size;
  h.lens.solid.pose = Pose{{-4 + 0.8 * 10, 0, 0}, glm::dquat(1, 0, 0, 0)};  // the last pose sent
  h.lensHistory = replayed.lensHistory;  // poses older than the span: no trace region
  h.sliceHistory = replayed.sliceHistory;
  EXPECT_EQ(frameAt(r, "rad", 5'000'000).image.rgba, referenceOf(hand, "rad", 5'000'000).rgba);
  EXPECT_NE(frameAt(r, "rad", 1'200'000).image.rgba, frameAt(r, "rad", 5'000'000).image.rgba);
}

TEST(ReplayScenarios, SculptThenReveal) {
  server::ReplayOptions o;
  const auto r = server::replayJournal(journalOf("sculpt"), o);
  const auto& s = *r.session;
  // The preset seeds 6 example solids into an empty sculpt region; then two saves, an undo and
  // a redo.
  ASSERT_EQ(s.scene().sculpt.saved.size(), 8u);
  EXPECT_EQ(s.scene().sculpt.saved[6].pose.position, glm::dvec3(-3, 0, 0));
  EXPECT_EQ(s.scene().sculpt.saved[7].pose.position, glm::dvec3(3, 0, 0));
  EXPECT_EQ(s.undoDepth(), 2u);
  EXPECT_EQ(s.redoDepth(), 0u);
  // Carved (lens away, sculpt hidden) and revealed frames against hand-built scenes.
  Scene hand = sessionScene();
  User& u = *hand.findUser("rad");
  const User& replayed = *s.scene().findUser("rad");
  u.regions = replayed.regions;
  u.lens.solid.shape = replayed.lens.solid.shape;
  u.lens.solid.size = replayed.lens.solid.size;
  u.lens.solid.pose.position = {0, 0, 40};
  u.lensHistory = replayed.lensHistory;
  u.sliceHistory = replayed.sliceHistory;
  for (const auto& so : s.scene().sculpt.saved) hand.sculpt.saved.push_back(so);
  const Image carved = frameAt(r, "rad", 800'000).image;
  const Image revealed = frameAt(r, "rad", 900'000).image;
  EXPECT_NE(carved.rgba, revealed.rgba);
  u.regions = replayed.regions;  // the revealed assignment
  EXPECT_EQ(revealed.rgba, referenceOf(hand, "rad", 900'000).rgba);
  // The bird's-eye view shows the carving too (the sculpt region is the session's) once the lens,
  // which it shows as well and which ranks above the sculpt region, has left the carved place.
  const FrameSnapshot bird = s.snapshot(server::kBirdseyeViewId, 900'000);
  FrameSnapshot uncarved = bird;
  auto plain = std::make_shared<Scene>(*bird.scene);
  plain->sculpt.saved.clear();
  uncarved.scene = plain;
  RenderSettings rs;
  rs.step = journalConfig().step;
  EXPECT_NE(ReferenceRenderer().render(bird, rs).image.rgba,
            ReferenceRenderer().render(uncarved, rs).image.rgba);
}

TEST(ReplayScenarios, InnerExplorationCameraInsideTheVolume) {
  const auto r = server::replayJournal(journalOf("inner"));
  const User& u = *r.session->scene().findUser("rad");
  EXPECT_EQ(u.regions[Region::Context].mode, Mode::Hidden);  // no context
  EXPECT_EQ(u.camera.projection, Projection::Perspective);
  EXPECT_EQ(u.camera.eye, glm::dvec3(0, -3, 0));  // inside the 16 mm phantom
  // The nudges moved the lens in its own frame: rotated about local y, then 1.5 mm along its axis.
  const glm::dvec3 axis = u.lens.solid.pose.orientation * glm::dvec3(0, 0, 1);
  EXPECT_NEAR(glm::length(u.lens.solid.pose.position - 1.5 * axis), 0.0, 1e-12);
  EXPECT_NEAR(axis.x, std::sin(0.3), 1e-12);
  Scene hand = sessionScene();
  User& h = *hand.findUser("rad");
  h.regions = u.regions;
  h.camera = u.camera;
  h.lens = u.lens;
  h.lensHistory = u.lensHistory;
  EXPECT_EQ(frameAt(r, "rad", 500'000).image.rgba, referenceOf(hand, "rad", 500'000).rgba);
}

}  // namespace
}  // namespace lensroom::test
