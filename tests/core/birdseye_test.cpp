// Other users' lenses in one view (User::showsLensesOf, the bird's-eye view of the meeting room):
// their precedence along a ray, their interiors in their owners' assignments, and the scene-file
// key, against hand-computed answers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "testkit/scenes.h"

using namespace lensroom;
using nlohmann::json;

namespace {

// A box centred on the y axis spanning [y0, y1] along y, [x0, x1] along x and [-8, 8] along z.
Solid boxY(double x0, double x1, double y0, double y1) {
  Solid s;
  s.shape = SolidShape::Box;
  s.pose.position = {0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0};
  s.size = {x1 - x0, y1 - y0, 16.0};
  return s;
}

struct Expected {
  double t0, t1;
  Region region;
  int shownLens;
};

void expectSegments(const RegionGeometry& g, const Ray& r, const std::vector<Expected>& want) {
  const auto segs = segmentRay(g, r, 0.0, 100.0);
  ASSERT_EQ(segs.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_DOUBLE_EQ(segs[i].t0, want[i].t0);
    EXPECT_DOUBLE_EQ(segs[i].t1, want[i].t1);
    EXPECT_EQ(segs[i].region, want[i].region);
    EXPECT_EQ(segs[i].shownLens, want[i].shownLens);
    // The point classification agrees at the segment's midpoint.
    int lens = -2;
    EXPECT_EQ(classifyPoint(g, r.at(0.5 * (want[i].t0 + want[i].t1)), &lens), want[i].region);
    EXPECT_EQ(lens, want[i].shownLens);
  }
}

}  // namespace

// A ray along +y from y = -50 (t = y + 50) through two overlapping shown lenses, a saved pose and
// a trace pose: shown lenses rank above sculpt and trace, the first listed wins their overlap, and
// the view's own lens ranks above them all.
TEST(ShownLenses, PrecedenceAlongARay) {
  const Ray r{{0.0, -50.0, 0.0}, {0.0, 1.0, 0.0}};
  RegionGeometry g;
  g.lenses = {boxY(-5, 5, 0, 10), boxY(-5, 5, 5, 20)};  // overlap y in [5, 10]
  g.sculpt = {boxY(-5, 5, 15, 25)};
  g.trace = {boxY(-5, 5, -10, 2)};
  const Region C = Region::Context, T = Region::Trace, S = Region::Sculpt, F = Region::Focus;
  expectSegments(g, r,
                 {{0, 40, C, -1},
                  {40, 50, T, -1},
                  {50, 60, F, 0},
                  {60, 70, F, 1},
                  {70, 75, S, -1},
                  {75, 100, C, -1}});
  // The other order: lens 0 (now the second solid) keeps only what lens 1 leaves.
  std::swap(g.lenses[0], g.lenses[1]);
  expectSegments(g, r,
                 {{0, 40, C, -1},
                  {40, 50, T, -1},
                  {50, 55, F, 1},
                  {55, 70, F, 0},
                  {70, 75, S, -1},
                  {75, 100, C, -1}});
  // The view's own lens over both.
  g.focus = boxY(-5, 5, 8, 12);
  expectSegments(g, r,
                 {{0, 40, C, -1},
                  {40, 50, T, -1},
                  {50, 55, F, 1},
                  {55, 58, F, 0},
                  {58, 62, F, -1},
                  {62, 70, F, 0},
                  {70, 75, S, -1},
                  {75, 100, C, -1}});
}

namespace {

constexpr double kAlpha = 0.05;  // context opacity per mm
const glm::dvec3 kRgb{1.0, 0.5, 0.25};

// Constant value 0.5 in a 64^3 grid of 1 mm voxels (world [-32, 32]^3), three lens users and the
// room user, who renders the context and shows the others' lenses. Lens boxes span y [-5, 5]
// (their axis, local z, turned onto world +y so depth 0 faces the camera) and z [-8, 8]:
// rad x [-24, -4] focus hidden; sur x [-12, 8] focus slice (overlapping rad in x [-12, -4]);
// off x [14, 26], lens disabled.
Scene roomScene(std::vector<std::string> shown) {
  Scene s = test::emptyScene(64, test::orthoCamera(64.0));
  s.datasets.push_back(
      test::makeDataset("vol", test::makeVolume(64, [](int, int, int) { return 0.5; })));
  s.transferFunctions["ctx"] = test::constantTf(kRgb, kAlpha);
  const glm::dquat axisToY =
      quaternionFromAxisAngle({1.0, 0.0, 0.0}, -0.5 * 3.14159265358979323846);
  auto lensUser = [&](const std::string& id, double x0, double x1) {
    User u = s.users.front();
    u.id = id;
    u.lens.enabled = true;
    u.lens.solid.shape = SolidShape::Box;
    u.lens.solid.pose = {{0.5 * (x0 + x1), 0.0, 0.0}, axisToY};
    u.lens.solid.size = {x1 - x0, 16.0, 10.0};
    return u;
  };
  User room = s.users.front();
  room.id = "room";
  room.regions[Region::Context] = test::assignment("vol", "ctx", Mode::Volume);
  room.showsLensesOf = std::move(shown);
  User rad = lensUser("rad", -24, -4);  // focus hidden: carves the context
  User sur = lensUser("sur", -12, 8);
  // The slice depth comes from sur's slice history (0: the lens's front face, y = -5), not from
  // the assignment's 0.5.
  sur.regions[Region::Focus] = test::assignment("vol", "ctx", Mode::Slice);
  sur.regions[Region::Focus].subvolumeFromHistory = true;
  sur.regions[Region::Focus].windowLevel = {1.0, 0.25};  // grey = 0.5 - (0.25 - 0.5) = 0.75
  sur.sliceHistory.record(0, 0.0);
  // The room's own regions stay the room's: its context is volume, its sculpt region hidden.
  User off = lensUser("off", 14, 26);
  off.lens.enabled = false;
  off.regions[Region::Focus] = test::assignment("vol", "ctx", Mode::Slice);
  s.users = {room, rad, sur, off};
  return s;
}

// 8-bit value of premultiplied colour c with opacity a over a black background.
int to8(double v) {
  return static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}
glm::ivec3 expected(const glm::dvec3& c) {
  return {to8(c.r), to8(c.g), to8(c.b)};
}
double slabAlpha(double mm) {
  return 1.0 - std::pow(1.0 - kAlpha, mm);
}

glm::ivec3 pixelAtX(const Image& im, double xMm) {
  // Orthographic, 64 mm over 64 px: pixel i covers x [i - 32, i - 31]; row 32 is z [-1, 0].
  const int i = static_cast<int>(std::floor(xMm + 32.0));
  const std::uint8_t* p = im.pixel(i, 32);
  return {p[0], p[1], p[2]};
}

}  // namespace

TEST(ShownLenses, RoomViewShowsEachLensInItsOwnersAssignment) {
  const glm::ivec3 context = expected(kRgb * slabAlpha(64.0));
  const glm::ivec3 carved = expected(kRgb * slabAlpha(54.0));  // 10 mm of the 64 hidden
  // 27 mm of context in front of sur's lens, then its opaque grey slice at the front face.
  const double front = slabAlpha(27.0);
  const glm::ivec3 slice = expected(kRgb * front + (1.0 - front) * glm::dvec3(0.75));
  const RenderSettings settings = test::exactSettings(1.0);
  auto render = [&](std::vector<std::string> shown) {
    const Scene s = roomScene(std::move(shown));
    return ReferenceRenderer().render(makeSnapshot(s, "room"), settings);
  };

  const RenderResult radFirst = render({"rad", "sur", "off"});
  EXPECT_EQ(pixelAtX(radFirst.image, -30.0), context);  // no lens
  EXPECT_EQ(pixelAtX(radFirst.image, -20.0), carved);   // rad's hidden lens carves the context
  EXPECT_EQ(pixelAtX(radFirst.image, -8.0), carved);    // overlap: rad is listed first
  EXPECT_EQ(pixelAtX(radFirst.image, 2.0), slice);      // sur's slice at its front face
  EXPECT_EQ(pixelAtX(radFirst.image, 20.0), context);   // off's lens is disabled: nothing
  EXPECT_FALSE(radFirst.depth.valid) << "the room's own lens is off: no depth tool";

  const RenderResult surFirst = render({"sur", "rad"});
  EXPECT_EQ(pixelAtX(surFirst.image, -20.0), carved);
  EXPECT_EQ(pixelAtX(surFirst.image, -8.0), slice);  // overlap: sur is listed first
  EXPECT_EQ(pixelAtX(surFirst.image, 2.0), slice);

  // Shown lenses are the only difference from the room's own view without them.
  const RenderResult none = render({});
  EXPECT_EQ(pixelAtX(none.image, -20.0), context);
  EXPECT_EQ(pixelAtX(none.image, 2.0), context);
}

TEST(ShownLenses, BadListsAreRefusedBeforeRendering) {
  Scene s = roomScene({"rad", "nobody"});
  EXPECT_EQ(s.validate(), "user \"room\" shows the lens of unknown user \"nobody\"");
  EXPECT_THROW(ReferenceRenderer().render(makeSnapshot(s, "room"), RenderSettings{}),
               std::invalid_argument);
  s.users[0].showsLensesOf = {"room"};
  EXPECT_EQ(s.validate(), "user \"room\" shows the lens of itself (its own lens is its focus)");
  s.users[0].showsLensesOf = {"rad", "rad"};
  EXPECT_EQ(s.validate(), "user \"room\" shows the lens of \"rad\" twice");
}

namespace {

DatasetLoader rampLoader() {
  return [](const std::filesystem::path&, const LoadOptions&) {
    std::vector<Volume> v;
    v.push_back(test::makeVolume(8, [](int i, int, int) { return i * 10.0; }));
    return LoadedDataset(std::move(v));
  };
}

json roomDoc() {
  return json::parse(R"({
    "datasets": [{"id": "head", "path": "a.nii"}],
    "transfer_functions": {"head": {"preset": "mr-default", "range": [0, 70]}},
    "users": [
      {"id": "room", "shows_lenses_of": "all",
       "regions": {"context": {"dataset": "head", "transfer_function": "head"}, "focus": {"mode": "hidden"},
                   "trace": {"mode": "hidden"}, "sculpt": {"mode": "hidden"}}},
      {"id": "rad", "regions": {"context": {"dataset": "head", "transfer_function": "head", "mode": "slice"},
                                "focus": {"dataset": "head", "transfer_function": "head"},
                                "trace": {"mode": "hidden"}, "sculpt": {"mode": "hidden"}}},
      {"id": "sur", "regions": {"context": {"mode": "hidden"}, "focus": {"mode": "hidden"},
                                "trace": {"mode": "hidden"}, "sculpt": {"mode": "hidden"}}}]
  })");
}

std::string errorOf(const json& doc) {
  try {
    sceneFromJson(doc, "/scenes", rampLoader());
  } catch (const SceneError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(ShownLenses, SceneFileKey) {
  // "all": every other user in file order, including users listed after this one.
  const Scene s = sceneFromJson(roomDoc(), "/scenes", rampLoader());
  EXPECT_EQ(s.users[0].showsLensesOf, (std::vector<std::string>{"rad", "sur"}));
  EXPECT_TRUE(s.users[1].showsLensesOf.empty());
  EXPECT_EQ(sceneToJson(sceneFromJson(sceneToJson(s), "/scenes", rampLoader())), sceneToJson(s));
  EXPECT_EQ(sceneToJson(s)["users"][0]["shows_lenses_of"], json({"rad", "sur"}));

  struct Case {
    json value;
    std::string error;
  };
  const std::vector<Case> cases = {
      {json({"sur", "nobody"}), "/users/0/shows_lenses_of/1: unknown user \"nobody\""},
      {json({"room"}), "/users/0/shows_lenses_of/0: a user does not list itself"},
      {json({"sur", "sur"}), "/users/0/shows_lenses_of/1: user \"sur\" listed twice"},
      {json("everyone"), "/users/0/shows_lenses_of: expected \"all\" or an array of user ids"},
      {json(3), "/users/0/shows_lenses_of: expected \"all\" or an array of user ids"},
      {json({1}), "/users/0/shows_lenses_of/0: expected a string"},
  };
  for (const auto& c : cases) {
    json doc = roomDoc();
    doc["users"][0]["shows_lenses_of"] = c.value;
    const std::string e = errorOf(doc);
    EXPECT_EQ(e.rfind(c.error, 0), 0u) << "got: " << e << "\nwant prefix: " << c.error;
  }
  // The single-user form has no other user to show.
  json single =
      json::parse(R"({"datasets": [{"id": "head", "path": "a.nii"}], "shows_lenses_of": "all"})");
  EXPECT_EQ(errorOf(single).rfind("/shows_lenses_of: unknown member", 0), 0u) << errorOf(single);
}
