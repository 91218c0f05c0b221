// The session (pending state edited by inputs, snapshots at frame boundaries, authority enforced
// in one place) and the scheduler, with explicit session times and no threads or renderer.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "protocol/messages.h"
#include "renderer/core/reference_renderer.h"
#include "server/default_scene.h"
#include "server/scheduler.h"
#include "server/session.h"
#include "tests/server/session_util.h"

namespace lensroom::server {
namespace {

using protocol::ErrorCode;
using test::lensPose;
using test::parse;
using test::threeUsers;

Session makeSession() {
  return Session(builtinScene(16, 32), threeUsers());
}

TEST(Session, UsersGetLensesAndViewsObserversOnlyWatch) {
  const Session s = makeSession();
  EXPECT_NE(s.scene().findUser("rad"), nullptr);
  EXPECT_NE(s.scene().findUser("sur"), nullptr);
  EXPECT_EQ(s.scene().findUser("obs"), nullptr);
  EXPECT_EQ(s.scene().findUser("main"), nullptr);  // the scene's template user has no login
  EXPECT_EQ(s.viewIds(), (std::vector<ViewId>{0, 1, 2}));
  EXPECT_EQ(s.viewName(0), "birdseye");
  EXPECT_EQ(s.viewName(2), "sur");
  EXPECT_EQ(s.userByToken("tok-sur-0123456789")->id, "sur");
  EXPECT_EQ(s.userByToken("nope"), nullptr);
}

TEST(Session, BadUserListsAreRefused) {
  auto users = threeUsers();
  users[1].token = users[0].token;
  EXPECT_THROW(Session(builtinScene(16, 32), users), std::invalid_argument);
  users = threeUsers();
  users[2].role = "janitor";
  EXPECT_THROW(Session(builtinScene(16, 32), users), std::invalid_argument);
}

TEST(Session, RadiologistTakesControlLocksDepthOnlyAndMoves) {
  Session s = makeSession();
  TimeUs t = 1000;
  // The surgeon cannot lock its own lens, nor may the radiologist before taking control.
  auto r = s.apply("sur", parse(R"({"type":"lock","target":"sur","depth_only":true})"), t);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::Denied);
  EXPECT_EQ(r.error->rule, "surgeon.lock_dof.self");
  r = s.apply("rad", parse(R"({"type":"lock","target":"sur","depth_only":true})"), t);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::NotInControl);
  EXPECT_EQ(r.error->rule, "radiologist.lock_dof.surgeon");

  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"take_control","target":"sur"})"), t).ok());
  EXPECT_EQ(s.controllerOf("sur"), "rad");
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"lock","target":"sur","depth_only":true})"), t).ok());
  EXPECT_TRUE(s.depthOnly("sur"));

  const Pose before = lensPose(s, "sur");
  r = s.apply("rad", parse(R"({"type":"lens_nudge","target":"sur","translate_mm":[0,0,5]})"),
              t += 1000);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(r.dirtyViews,
            (std::vector<ViewId>{2, kBirdseyeViewId}));  // the bird's-eye view shows it
  const Pose after = lensPose(s, "sur");
  // 5 mm along the lens axis; the rotation untouched (exactly: nothing rotated it).
  EXPECT_NEAR(glm::length(after.position - before.position), 5.0,
              1e-12);  // rounding of a 5 mm move
  EXPECT_NEAR(glm::dot(after.position - before.position, before.axis(2)), 5.0, 1e-12);
  EXPECT_EQ(after.orientation, before.orientation);

  // The surgeon moving across the axis: refused, nothing changes.
  r = s.apply("sur", parse(R"({"type":"lens_nudge","translate_mm":[3,0,0]})"), t += 1000);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::DofLocked);
  EXPECT_EQ(r.error->field, "/translate_mm");
  EXPECT_EQ(r.error->rule, "surgeon.move_lens.self");
  EXPECT_EQ(lensPose(s, "sur"), after);
  // ... along the axis: allowed.
  ASSERT_TRUE(
      s.apply("sur", parse(R"({"type":"lens_nudge","translate_mm":[0,0,-2]})"), t += 1000).ok());
  // A tracker pose is projected onto the free axis.
  const Pose p0 = lensPose(s, "sur");
  const glm::dvec3 target = p0.position + glm::dvec3(7.0, 0.0, 0.0) + 4.0 * p0.axis(2);
  const std::string pose = R"({"type":"lens_pose","target":"sur","position":[)" +
                           std::to_string(target.x) + "," + std::to_string(target.y) + "," +
                           std::to_string(target.z) + R"(],"orientation":[0,1,0,0]})";
  ASSERT_TRUE(s.apply("sur", parse(pose), t += 1000).ok());
  const Pose p1 = lensPose(s, "sur");
  EXPECT_EQ(p1.orientation, p0.orientation);
  const glm::dvec3 d = p1.position - p0.position;
  // Only the axial part of the request moved the lens (std::to_string keeps 6 decimals: 1e-5 mm).
  EXPECT_NEAR(glm::length(d - glm::dot(d, p0.axis(2)) * p0.axis(2)), 0.0, 1e-5);
  EXPECT_NEAR(glm::dot(d, p0.axis(2)), 4.0 + glm::dot(glm::dvec3(7, 0, 0), p0.axis(2)), 1e-5);

  // The surgeon never acts on the radiologist's lens.
  const Pose radBefore = lensPose(s, "rad");
  r = s.apply("sur", parse(R"({"type":"lens_nudge","target":"rad","translate_mm":[1,0,0]})"),
              t += 1000);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::Denied);
  EXPECT_EQ(r.error->rule, "surgeon.move_lens.radiologist");
  EXPECT_EQ(lensPose(s, "rad"), radBefore);

  // Release hands the lens back unlocked.
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"release_control","target":"sur"})"), t).ok());
  EXPECT_FALSE(s.controllerOf("sur"));
  EXPECT_FALSE(s.depthOnly("sur"));
  EXPECT_TRUE(
      s.apply("sur", parse(R"({"type":"lens_nudge","translate_mm":[3,0,0]})"), t += 1000).ok());
}

// "Start where I am": copy_lens puts the radiologist's lens pose, shape and size on the surgeon's
// lens, and with "assignment" the radiologist's focus rendering too, under set_regions.
TEST(Session, CopyLensCarriesTheFocusAssignmentWhenAsked) {
  Session s = makeSession();
  TimeUs t = 1000;
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"set_assignment","region":"focus","mode":"subvolume",
                                "chromadepth":true})"),
                      t)
                  .ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"lens_nudge","translate_mm":[3,0,0]})"), t).ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"take_control","target":"sur"})"), t).ok());
  const Assignment surFocus = s.scene().findUser("sur")->regions[Region::Focus];
  const Assignment radFocus = s.scene().findUser("rad")->regions[Region::Focus];
  ASSERT_NE(surFocus, radFocus);
  // Pose only (the default, as recorded sessions have it).
  auto r = s.apply("rad", parse(R"({"type":"copy_lens","target":"sur"})"), t += 1000);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(s.scene().findUser("sur")->lens.solid, s.scene().findUser("rad")->lens.solid);
  EXPECT_EQ(s.scene().findUser("sur")->regions[Region::Focus], surFocus);
  // With the assignment.
  r = s.apply("rad", parse(R"({"type":"copy_lens","target":"sur","assignment":true})"), t += 1000);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(s.scene().findUser("sur")->regions[Region::Focus], radFocus);
  EXPECT_EQ(s.stateJson(t)["users"][1]["regions"]["focus"]["mode"], "subvolume");
  // A role that may not set the target's regions copies nothing at all.
  Session denied = makeSession();
  ASSERT_TRUE(
      denied.apply("rad", parse(R"({"type":"set_assignment","region":"focus","mode":"slice"})"), t)
          .ok());
  const Solid radLens = denied.scene().findUser("rad")->lens.solid;
  r = denied.apply("sur", parse(R"({"type":"copy_lens","target":"rad","assignment":true})"), t);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(denied.scene().findUser("rad")->lens.solid, radLens);
}

// Size and shape at run time: the owner changes them; a lock fixes them for whoever is held to
// it (by default the surgeon and the radiologist in control); the controller lifts the lock and
// resizes; an observer changes nothing.
TEST(Session, LensShapeAndSizeUnderAuthorityAndLocks) {
  Session s = makeSession();
  TimeUs t = 1000;
  auto r = s.apply("sur", parse(R"({"type":"lens_shape","shape":"box","size_mm":[12,14,30]})"), t);
  ASSERT_TRUE(r.ok()) << r.error->message;
  const Solid& sur = s.scene().findUser("sur")->lens.solid;
  EXPECT_EQ(sur.shape, SolidShape::Box);
  EXPECT_EQ(sur.size, glm::dvec3(12, 14, 30));
  EXPECT_NE(std::find(r.dirtyViews.begin(), r.dirtyViews.end(), kBirdseyeViewId),
            r.dirtyViews.end());
  EXPECT_EQ(s.stateJson(t)["users"][1]["lens"]["shape"], "box");
  // Locked by the radiologist: the surgeon's resize is refused, the radiologist's goes through.
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"take_control","target":"sur"})"), t).ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"lock","target":"sur","depth_only":true})"), t).ok());
  r = s.apply("sur", parse(R"({"type":"lens_shape","size_mm":[40,40,40]})"), t);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::DofLocked);
  EXPECT_EQ(r.error->field, "/size_mm");
  EXPECT_EQ(s.scene().findUser("sur")->lens.solid.size, glm::dvec3(12, 14, 30));
  // The controller is held to the locks too (radiologist.move_lens.surgeon: within the locks);
  // it lifts them, and resizes.
  r = s.apply("rad", parse(R"({"type":"lens_shape","target":"sur","size_mm":[8,8,20]})"), t);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::DofLocked);
  EXPECT_EQ(r.error->rule, "radiologist.move_lens.surgeon");
  ASSERT_TRUE(
      s.apply("rad", parse(R"({"type":"lock","target":"sur","depth_only":false})"), t).ok());
  r = s.apply("rad", parse(R"({"type":"lens_shape","target":"sur","size_mm":[8,8,20]})"), t);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(s.scene().findUser("sur")->lens.solid.size, glm::dvec3(8, 8, 20));
  // Nobody acts on a radiologist's lens; an observer has none of its own.
  EXPECT_FALSE(
      s.apply("sur", parse(R"({"type":"lens_shape","target":"rad","shape":"sphere"})"), t).ok());
  EXPECT_FALSE(s.apply("obs", parse(R"({"type":"lens_shape","shape":"sphere"})"), t).ok());
  EXPECT_EQ(s.scene().findUser("rad")->lens.solid.shape,
            makeSession().scene().findUser("rad")->lens.solid.shape);
}

TEST(Session, WorldAxisLocksRefuseNudgesThatTouchThem) {
  Session s = makeSession();
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"take_control","target":"sur"})"), 1).ok());
  ASSERT_TRUE(
      s.apply("rad", parse(R"({"type":"lock","target":"sur","rotation":[false,false,true]})"), 2)
          .ok());
  auto r = s.apply("sur", parse(R"({"type":"lens_nudge","rotate_rad":[0,0,0.1]})"), 3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->field, "/rotate_rad");
  EXPECT_TRUE(s.apply("sur", parse(R"({"type":"lens_nudge","rotate_rad":[0.1,0,0]})"), 4).ok());
}

TEST(Session, ObserverChangesNothingButMayWatch) {
  Session s = makeSession();
  const auto before = s.stateJson(10);
  for (const char* m : {R"({"type":"sculpt","action":"save"})",
                        R"({"type":"lens_nudge","target":"sur","translate_mm":[1,0,0]})",
                        R"({"type":"camera","view":"birdseye","eye":[0,-100,0]})",
                        R"({"type":"take_control","target":"sur"})"}) {
    const auto r = s.apply("obs", parse(m), 10);
    ASSERT_FALSE(r.ok()) << m;
    EXPECT_TRUE(r.error->code == ErrorCode::Denied || r.error->code == ErrorCode::UnknownTarget)
        << m;
  }
  EXPECT_EQ(s.stateJson(10), before);
  const auto r =
      s.apply("obs", parse(R"({"type":"subscribe","views":["birdseye","rad","sur","rad"]})"), 10);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r.subscription, (std::vector<ViewId>{0, 1, 2}));
  const auto self = s.apply("obs", parse(R"({"type":"subscribe","views":["self"]})"), 10);
  ASSERT_FALSE(self.ok());
  EXPECT_EQ(self.error->code, ErrorCode::UnknownView);
  EXPECT_EQ(self.error->field, "/views/0");
}

TEST(Session, SculptSaveUndoRedoClear) {
  Session s = makeSession();
  EXPECT_EQ(s.apply("rad", parse(R"({"type":"sculpt","action":"undo"})"), 1).error->code,
            ErrorCode::Unavailable);
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"sculpt","action":"save"})"), 2).ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"lens_nudge","translate_mm":[0,0,3]})"), 3).ok());
  const auto r = s.apply("sur", parse(R"({"type":"sculpt","action":"save"})"), 4);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.dirtyViews, (std::vector<ViewId>{0, 1, 2}));  // the sculpt region is in every view
  EXPECT_EQ(s.scene().sculpt.saved.size(), 2u);
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"sculpt","action":"clear"})"), 5).ok());
  EXPECT_TRUE(s.scene().sculpt.saved.empty());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"sculpt","action":"undo"})"), 6).ok());
  EXPECT_EQ(s.scene().sculpt.saved.size(), 2u);
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"sculpt","action":"undo"})"), 7).ok());
  EXPECT_EQ(s.scene().sculpt.saved.size(), 1u);
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"sculpt","action":"redo"})"), 8).ok());
  EXPECT_EQ(s.scene().sculpt.saved.size(), 2u);
  EXPECT_EQ(s.scene().sculpt.saved[1].pose, lensPose(s, "sur"));
}

TEST(Session, RefusedInputsChangeNothing) {
  Session s = makeSession();
  const auto before = s.stateJson(5);
  const char* bad[] = {
      R"({"type":"set_assignment","region":"focus","dataset":"nope"})",
      R"({"type":"set_assignment","target":"ghost","region":"focus","mode":"slice"})",
      R"({"type":"set_preset","name":"no-such-preset"})",
      R"({"type":"camera","eye":[0,0,0],"target":[0,0,0]})",
      R"({"type":"camera","eye":[0,-100,0],"target":[0,0,0],"up":[0,1,0]})",
      R"({"type":"copy_lens","target":"sur"})",
      R"({"type":"subscribe","views":["nobody"]})",
  };
  for (const char* m : bad) {
    const auto r = s.apply("rad", parse(m), 5);
    EXPECT_FALSE(r.ok()) << m;
  }
  EXPECT_EQ(s.stateJson(5), before);
}

TEST(Session, ReplayOfTheSameInputsGivesTheSameState) {
  // apply() is a pure function of (state, input, time): the basis of the journal's replay.
  const std::pair<TimeUs, std::string> inputs[] = {
      {100, R"({"type":"take_control","target":"sur"})"},
      {200, R"({"type":"copy_lens","target":"sur"})"},
      {300,
       R"({"type":"lens_nudge","target":"sur","translate_mm":[1,2,3],"rotate_rad":[0.1,0,0]})"},
      {400, R"({"type":"slice_scroll","delta":0.2})"},
      {500, R"({"type":"sculpt","action":"save"})"},
      {600, R"({"type":"trace","paused":true})"},
  };
  Session a = makeSession(), b = makeSession();
  for (const auto& [t, m] : inputs) {
    a.apply("rad", parse(m), t);
    b.apply("rad", parse(m), t);
  }
  EXPECT_EQ(a.stateJson(700), b.stateJson(700));
  EXPECT_EQ(a.scene().findUser("sur")->lensHistory, b.scene().findUser("sur")->lensHistory);
}

TEST(Session, SnapshotsAreImmutableCopies) {
  Session s = makeSession();
  const FrameSnapshot snap = s.snapshot(1, 1000);
  const Pose taken = snap.scene->findUser("rad")->lens.solid.pose;
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"lens_nudge","translate_mm":[0,0,9]})"), 1100).ok());
  EXPECT_EQ(snap.scene->findUser("rad")->lens.solid.pose, taken);  // the frame keeps its state
  EXPECT_NE(lensPose(s, "rad"), taken);
  const FrameSnapshot bird = s.snapshot(0, 1200);
  EXPECT_EQ(bird.userId, kBirdseyeUserId);
  EXPECT_FALSE(bird.scene->findUser(kBirdseyeUserId)->lens.enabled);
}

// The bird's-eye view shows every lens user's lens with its interior (observers have none), so a
// move of the surgeon's lens makes it dirty, and its frame changes only where the surgeon's lens
// was or is now.
TEST(Session, BirdseyeViewShowsEveryLensAndChangesOnlyInsideTheMovedOne) {
  Session s = makeSession();
  const FrameSnapshot before = s.snapshot(kBirdseyeViewId, 1000);
  EXPECT_EQ(before.scene->findUser(kBirdseyeUserId)->showsLensesOf,
            (std::vector<std::string>{"rad", "sur"}));
  // Both lenses start where the template put them; rad is listed first and covers sur's there.
  const Solid oldLens = s.scene().findUser("sur")->lens.solid;
  ASSERT_EQ(oldLens, s.scene().findUser("rad")->lens.solid);
  const auto r = s.apply("sur", parse(R"({"type":"lens_nudge","translate_mm":[4,0,0]})"), 1100);
  ASSERT_TRUE(r.ok());
  EXPECT_NE(std::find(r.dirtyViews.begin(), r.dirtyViews.end(), kBirdseyeViewId),
            r.dirtyViews.end());
  const Solid newLens = s.scene().findUser("sur")->lens.solid;
  const FrameSnapshot after = s.snapshot(kBirdseyeViewId, 1200);

  RenderSettings settings;
  settings.step = 1.0;
  settings.resolutionScale = 48.0 / before.viewport.width;  // 48 px: seconds on the reference
  ReferenceRenderer ref;
  const Image a = ref.render(before, settings).image, b = ref.render(after, settings).image;
  ASSERT_EQ(a.width, 48);
  const Camera& cam = before.scene->findUser(kBirdseyeUserId)->camera;
  int changed = 0, changedOutside = 0;
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) {
      if (std::equal(a.pixel(x, y), a.pixel(x, y) + 3, b.pixel(x, y))) continue;
      ++changed;
      const Ray ray = pixelRay(cam, a.width, a.height, x, y);
      if (intersectSolid(oldLens, ray).empty() && intersectSolid(newLens, ray).empty())
        ++changedOutside;
    }
  }
  EXPECT_GT(changed, 20) << "the moved lens shows in the bird's-eye frame";
  EXPECT_EQ(changedOutside, 0) << "pixels whose rays meet neither the old nor the new lens";
  // A view that shows no lens of the surgeon (the radiologist's own) does not change.
  EXPECT_EQ(ref.render(s.snapshot(1, 1200), settings).image.rgba,
            ref.render(s.snapshot(1, 1000), settings).image.rgba);
}

TEST(Session, SliceScrollAnimatesUntilTheSubvolumeShrinks) {
  Session s = makeSession();
  EXPECT_FALSE(s.animating(1, 0));
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"trace","enabled":false})"), 0).ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"slice_scroll","depth":0.2})"), 1'000'000).ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"slice_scroll","depth":0.6})"), 1'100'000).ok());
  EXPECT_TRUE(s.animating(1, 1'200'000));
  const TimeUs span = s.scene().findUser("rad")->sliceHistory.spanUs;
  EXPECT_FALSE(s.animating(1, 1'000'000 + span + 1));  // the old entry expired: one slice left
}

TEST(Session, SliceHistorySpanSetsWhichSlicesTheSubvolumeSpans) {
  Session s = makeSession();
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"trace","enabled":false})"), 0).ok());
  auto r = s.apply("rad", parse(R"({"type":"slice_history","span_s":0.5})"), 10);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(s.scene().findUser("rad")->sliceHistory.spanUs, 500'000);
  EXPECT_EQ(s.stateJson(10)["users"][0]["slice_history"]["span_s"], 0.5);
  // Slices 0.4 s apart: with a 0.5 s span the sub-volume at 1.3 s reaches back to the second.
  for (const auto& [t, d] : {std::pair{1'000'000, 0.2}, {1'400'000, 0.5}, {1'800'000, 0.7}}) {
    ASSERT_TRUE(
        s.apply("rad", parse(nlohmann::json{{"type", "slice_scroll"}, {"depth", d}}.dump()), t)
            .ok());
  }
  const auto sub = s.scene().findUser("rad")->sliceHistory.subvolume(1'800'000);
  ASSERT_TRUE(sub);
  EXPECT_DOUBLE_EQ(sub->first, 0.5);
  EXPECT_DOUBLE_EQ(sub->second, 0.7);
  // A set_regions effect: the surgeon may not set the radiologist's, nor the observer its own.
  r = s.apply("sur", parse(R"({"type":"slice_history","target":"rad","span_s":9})"), 20);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::Denied);
  EXPECT_FALSE(s.apply("obs", parse(R"({"type":"slice_history","span_s":9})"), 20).ok());
  EXPECT_EQ(s.scene().findUser("rad")->sliceHistory.spanUs, 500'000);
}

TEST(Session, TraceFalloffDistanceIsSetAndShown) {
  Session s = makeSession();
  const auto r = s.apply("rad", parse(R"({"type":"trace","distance_falloff_mm":80})"), 10);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_EQ(s.scene().findUser("rad")->regions.traceBlend.distanceFalloffMm, 80.0);
  EXPECT_EQ(s.stateJson(10)["users"][0]["trace"]["distance_falloff_mm"], 80.0);
  EXPECT_FALSE(
      s.apply("sur", parse(R"({"type":"trace","target":"rad","distance_falloff_mm":5})"), 11).ok());
  EXPECT_EQ(s.scene().findUser("rad")->regions.traceBlend.distanceFalloffMm, 80.0);
}

// ---- scheduler ----------------------------------------------------------------------------

const auto kAll = [](ViewId) { return true; };

TEST(Scheduler, StaticSceneCostsNoRenders) {
  Scheduler sch;
  TimeUs wake = 0;
  EXPECT_FALSE(sch.next(0, kAll, &wake));
  EXPECT_EQ(wake, INT64_MAX);
  EXPECT_FALSE(sch.next(10'000'000, kAll, &wake));
}

TEST(Scheduler, InputsCoalesceAndRefineAfterInputStops) {
  Scheduler sch(SchedulerConfig{150'000, 33'333});
  TimeUs wake = 0;
  for (TimeUs t = 0; t < 50; t += 10) sch.markDirty(1, t, true);  // five poses, one frame
  auto job = sch.next(50, kAll, &wake);
  ASSERT_TRUE(job);
  EXPECT_EQ(job->view, 1u);
  EXPECT_FALSE(job->fullQuality);           // input is moving
  EXPECT_FALSE(sch.next(60, kAll, &wake));  // one render per view at a time
  sch.finished(*job, false);
  EXPECT_FALSE(sch.next(100, kAll, &wake));
  EXPECT_EQ(wake, 40 + 150'000);  // the refine is due after the last input
  job = sch.next(40 + 150'000, kAll, &wake);
  ASSERT_TRUE(job);
  EXPECT_TRUE(job->fullQuality);
  sch.finished(*job, false);
  EXPECT_FALSE(sch.next(10'000'000, kAll, &wake));
  EXPECT_EQ(sch.framesStarted(1), 2u);
}

TEST(Scheduler, DiscreteChangesRenderAtFullQualityAtOnce) {
  Scheduler sch;
  TimeUs wake = 0;
  sch.markDirty(2, 5, false);
  const auto job = sch.next(5, kAll, &wake);
  ASSERT_TRUE(job);
  EXPECT_TRUE(job->fullQuality);
}

TEST(Scheduler, AnimationsStayDirtyUntilTheyEnd) {
  Scheduler sch(SchedulerConfig{150'000, 33'333});
  TimeUs wake = 0;
  sch.markDirty(1, 0, false);
  auto job = sch.next(0, kAll, &wake);
  sch.finished(*job, true);  // the session says: still animating
  EXPECT_FALSE(sch.next(1000, kAll, &wake));
  EXPECT_EQ(wake, 33'333);  // paced
  job = sch.next(33'333, kAll, &wake);
  ASSERT_TRUE(job);
  sch.finished(*job, false);  // the animation ended with this frame
  EXPECT_FALSE(sch.next(1'000'000, kAll, &wake));
  EXPECT_EQ(sch.framesStarted(1), 2u);
}

TEST(Scheduler, UnsubscribedViewsWaitDirty) {
  Scheduler sch;
  TimeUs wake = 0;
  sch.markDirty(3, 0, false);
  EXPECT_FALSE(sch.next(
      1, [](ViewId) { return false; }, &wake));
  EXPECT_TRUE(sch.dirty(3));
  EXPECT_TRUE(sch.next(2, kAll, &wake));
}

TEST(Scheduler, OldestRequestFirst) {
  Scheduler sch;
  TimeUs wake = 0;
  sch.markDirty(2, 10, false);
  sch.markDirty(1, 20, false);
  EXPECT_EQ(sch.next(30, kAll, &wake)->view, 2u);
  EXPECT_EQ(sch.next(30, kAll, &wake)->view, 1u);
}

// A mode or preset change is on screen one frame after it in the view of the user who made it,
// though other views have moved for longer; the other views it touches wait their turn.
TEST(Scheduler, ADiscreteChangeGoesBeforeOlderMotion) {
  Scheduler sch;
  TimeUs wake = 0;
  sch.markDirty(1, 10, true);         // the surgeon moving
  sch.markDirty(3, 15, true);         // the bird's-eye view, following the surgeon
  sch.markDirty(2, 20, false, true);  // the radiologist's preset, in the radiologist's view
  sch.markDirty(3, 20, false);        // ... which the bird's-eye view shows too
  auto a = sch.next(30, kAll, &wake);
  auto b = sch.next(30, kAll, &wake);
  auto c = sch.next(30, kAll, &wake);
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->view, 2u) << "its user's discrete change";
  EXPECT_EQ(b->view, 1u) << "then the oldest request";
  EXPECT_EQ(c->view, 3u);
  // Once drawn, the next change of the same view is motion again: the oldest first.
  for (const auto& j : {*a, *b, *c}) sch.finished(j, false);
  sch.markDirty(1, 40, true);
  sch.markDirty(2, 50, true);
  EXPECT_EQ(sch.next(60, kAll, &wake)->view, 1u);
}

// While another view moves, the change goes first as an interactive frame and then refines; with
// nothing else moving it is drawn at full quality at once.
TEST(Scheduler, ADiscreteChangeBesideMotionShowsQuicklyThenRefines) {
  Scheduler sch;  // refineDelayUs: 150 ms
  TimeUs wake = 0;
  sch.markDirty(1, 10, true);         // the surgeon moving
  sch.markDirty(2, 20, false, true);  // the radiologist's preset
  auto quick = sch.next(30, kAll, &wake);
  ASSERT_TRUE(quick);
  EXPECT_EQ(quick->view, 2u);
  EXPECT_FALSE(quick->fullQuality) << "beside motion: a quick frame first";
  sch.finished(*quick, false);
  auto mover = sch.next(40, kAll, &wake);
  ASSERT_TRUE(mover);
  EXPECT_EQ(mover->view, 1u);
  auto refine = sch.next(41, kAll, &wake);
  ASSERT_TRUE(refine) << "the refinement is due at once: the view itself did not move";
  EXPECT_EQ(refine->view, 2u);
  EXPECT_TRUE(refine->fullQuality);
  // Alone (the surgeon stopped long ago), a change is drawn at full quality at once.
  for (const auto& j : {*mover, *refine}) sch.finished(j, false);
  sch.markDirty(2, 2'000'000, false, true);
  auto alone = sch.next(2'000'010, kAll, &wake);
  ASSERT_TRUE(alone);
  EXPECT_TRUE(alone->fullQuality);
}

// A client sending discrete inputs without pause (tried as a hostile client would) does not
// take the render thread from the others: its view goes first at most once a second.
TEST(Scheduler, DiscreteInputsWithoutPauseGoFirstOnceASecond) {
  Scheduler sch;  // discretePriorityIntervalUs: 1 s
  TimeUs wake = 0;
  int moverFrames = 0;
  for (TimeUs t = 0; t < 2'000'000; t += 50'000) {  // 20 frames a second
    sch.markDirty(1, t, true);                      // a user moving
    sch.markDirty(2, t + 1, false, true);           // the flood, newer each time
    auto job = sch.next(t + 2, kAll, &wake);
    ASSERT_TRUE(job);
    if (job->view == 1) ++moverFrames;
    sch.finished(*job, false);
  }
  // Oldest first, the two alternate: the moving view gets half of the 40 frames (none if the
  // flood always went first).
  EXPECT_GE(moverFrames, 19);
}

}  // namespace
}  // namespace lensroom::server
