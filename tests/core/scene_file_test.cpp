// Scene files: round trip, and errors that name the JSON pointer of what is wrong.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "renderer/core/presets.h"
#include "renderer/core/scene_file.h"
#include "testkit/scenes.h"

using namespace lensroom;
using nlohmann::json;

namespace {

// In-memory volumes for any path: "a.nii" -> 8^3 ramp; "series.nii" with allFrames -> 3 frames.
DatasetLoader fakeLoader() {
  return [](const std::filesystem::path& p, const LoadOptions& o) {
    if (p.filename() == "broken.nii") throw LoadError(p.string() + ": not a NIfTI file");
    std::vector<Volume> frames;
    const int n = p.filename() == "series.nii" && o.allFrames ? 3 : 1;
    for (int f = 0; f < n; ++f) {
      frames.push_back(test::makeVolume(8, [f](int i, int, int) { return i * 10.0 + f; }));
    }
    return frames;
  };
}

json baseDoc() {
  return json::parse(R"({
    "format": "lensroom-scene", "version": 1,
    "datasets": [{"id": "head", "path": "a.nii"}, {"id": "brain", "path": "b.nii"}],
    "transfer_functions": {"head": {"preset": "mr-default", "range": [0, 70]},
                           "brain": {"preset": "mr-brain", "dataset": "brain"}},
    "camera": {"eye": [0, -30, 0], "target": [0, 0, 0], "up": [0, 0, 1]},
    "preset": {"name": "focus-context", "context": "head", "context_tf": "head",
               "focus": "brain", "focus_tf": "brain"},
    "regions": {"focus": {"mode": "volume"}}
  })");
}

std::string errorOf(const json& doc) {
  try {
    sceneFromJson(doc, "/scenes", fakeLoader());
  } catch (const SceneError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(SceneFile, UnknownModeNamesItsPath) {
  json doc = baseDoc();
  doc["regions"]["focus"]["mode"] = "volum";
  EXPECT_EQ(errorOf(doc).rfind("/regions/focus/mode: unknown mode \"volum\"", 0), 0u)
      << errorOf(doc);
}

TEST(SceneFile, ErrorsNameThePath) {
  struct Case {
    std::function<void(json&)> edit;
    std::string prefix;
  };
  const std::vector<Case> cases = {
      {[](json& d) {
         d["lens"] = {{"orientation", {2.0, 0.0, 0.0, 0.0}}};
       },
       "/lens/orientation: quaternion"},
      {[](json& d) {
         d["lens"] = {{"size", {1.0, -1.0, 1.0}}};
       },
       "/lens/size/1: number"},
      {[](json& d) {
         d["lens"] = {{"sise", 3}};
       },
       "/lens/sise: unknown member"},
      {[](json& d) { d["regions"]["focus"]["dataset"] = "liver"; },
       "/regions/focus/dataset: unknown dataset"},
      {[](json& d) {
         d["regions"]["trace"] = {{"slice_depth", 1.5}};
       },
       "/regions/trace/slice_depth: number 1.5 out of range"},
      {[](json& d) { d["datasets"][1]["path"] = "broken.nii"; },
       "/datasets/1/path: /scenes/broken.nii: not a NIfTI"},
      {[](json& d) { d["preset"]["name"] = "focus-contex"; },
       "/preset/name: unknown preset \"focus-contex\""},
      {[](json& d) {
         d["camera"]["eye"] = {0, 0, 0};
       },
       "/camera: camera eye and target coincide"},
      {[](json& d) {
         d["history"] = {{"slice", {{"entries", {{5, 0.5}, {4, 0.5}}}}}};
       },
       "/history/slice/entries/1/0: slice history"},
      {[](json& d) { d["camera"]["fov_y_deg"] = "wide"; },
       "/camera/fov_y_deg: expected a number, got string"},
  };
  for (const auto& c : cases) {
    json doc = baseDoc();
    c.edit(doc);
    const std::string e = errorOf(doc);
    EXPECT_EQ(e.rfind(c.prefix, 0), 0u) << "got: " << e << "\nwant prefix: " << c.prefix;
  }
}

TEST(SceneFile, NonFiniteNumbersAreRefused) {
  json doc = baseDoc();
  doc["lens"] = {{"position", {0.0, std::numeric_limits<double>::infinity(), 0.0}}};
  EXPECT_EQ(errorOf(doc).rfind("/lens/position/1: number is not finite", 0), 0u) << errorOf(doc);
  doc = baseDoc();
  doc["lens"] = {{"position", {0.0, std::nan(""), 0.0}}};
  // nlohmann stores NaN as a number; it must not get through.
  EXPECT_EQ(errorOf(doc).rfind("/lens/position/1: number is not finite", 0), 0u) << errorOf(doc);
}

TEST(SceneFile, NearlyUnitQuaternionIsRenormalised) {
  json doc = baseDoc();
  doc["lens"] = {{"orientation", {1.0005, 0.0, 0.0, 0.0}}};
  const Scene s = sceneFromJson(doc, "/scenes", fakeLoader());
  const glm::dquat q = s.users[0].lens.solid.pose.orientation;
  // Renormalised by one division: unit length to the last bit or two.
  EXPECT_NEAR(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z, 1.0, 1e-15);
}

TEST(SceneFile, PresetThenOverridesThenRoundTrip) {
  json doc = baseDoc();
  doc["regions"]["focus"] = {
      {"mode", "subvolume"}, {"chromadepth", true}, {"subvolume", {0.2, 0.6}}};
  doc["time"] = {{"now_us", 1500000}};
  doc["history"] = {{"slice", {{"span_s", 1.0}, {"entries", {{1000000, 0.3}, {1400000, 0.7}}}}},
                    {"lens", {{"entries", {{{"t_us", 1000000}, {"position", {1, 2, 3}}}}}}}};
  doc["sculpt"] = {{"saved", {{{"shape", "cylinder"}, {"size", {5, 5, 10}}}}}};
  const Scene s = sceneFromJson(doc, "/scenes", fakeLoader());
  ASSERT_EQ(s.users.size(), 1u);
  const User& u = s.users[0];
  EXPECT_EQ(u.lens.solid.shape, SolidShape::Cylinder) << "from the preset";
  EXPECT_EQ(u.regions[Region::Focus].mode, Mode::Subvolume) << "override";
  EXPECT_TRUE(u.regions[Region::Focus].chromadepth);
  EXPECT_EQ(u.regions[Region::Focus].dataset, "brain") << "kept from the preset";
  EXPECT_EQ(u.sliceHistory.entries.size(), 2u);
  EXPECT_EQ(s.sculpt.saved.size(), 1u);
  // At now = 1.5 s with a 1 s span both entries count: the planes are 0.3 and 0.7.
  const RegionSet r = resolvedRegionsAt(u, s.nowUs);
  EXPECT_EQ(r[Region::Focus].subvolumeFront, 0.3);
  EXPECT_EQ(r[Region::Focus].subvolumeBack, 0.7);

  // Saving and loading gives the same document (datasets are reloaded through the loader).
  const json saved = sceneToJson(s);
  const Scene again = sceneFromJson(saved, "/scenes", fakeLoader());
  EXPECT_EQ(sceneToJson(again), saved);
  // And the same pixels.
  ReferenceRenderer ref;
  RenderSettings q;
  FrameSnapshot a = makeSnapshot(s, "main"), b = makeSnapshot(again, "main");
  a.viewport = b.viewport = {16, 16};
  EXPECT_EQ(ref.render(a, q).image.rgba, ref.render(b, q).image.rgba);
}

TEST(SceneFile, FourDDatasetPlaysOnTheClock) {
  json doc = baseDoc();
  doc["datasets"][1] = {{"id", "brain"},
                        {"path", "series.nii"},
                        {"all_frames", true},
                        {"frame_rate_hz", 2.0},
                        {"loop", true}};
  const Scene s = sceneFromJson(doc, "/scenes", fakeLoader());
  const Dataset& d = *s.findDataset("brain");
  ASSERT_EQ(d.frames.size(), 3u);
  EXPECT_EQ(d.frameIndexAt(0), 0);
  EXPECT_EQ(d.frameIndexAt(499999), 0);
  EXPECT_EQ(d.frameIndexAt(500000), 1);
  EXPECT_EQ(d.frameIndexAt(1000000), 2);
  EXPECT_EQ(d.frameIndexAt(1500000), 0) << "loops";
  EXPECT_EQ(d.frameAt(1000000).at(0, 0, 0), 2.0f);
  // The frame shown changes the pixels.
  FrameSnapshot a = makeSnapshot(s, "main");
  a.viewport = {12, 12};
  FrameSnapshot b = a;
  b.timeUs = 500000;
  ReferenceRenderer ref;
  EXPECT_NE(ref.render(a, RenderSettings{}).image.rgba, ref.render(b, RenderSettings{}).image.rgba);
}

TEST(SceneFile, MultiUserForm) {
  json doc = baseDoc();
  for (const char* k : {"camera", "preset", "regions"}) doc.erase(k);
  doc["users"] = json::parse(R"([
    {"id": "radiologist", "camera": {"eye": [0, -30, 0]}},
    {"id": "surgeon", "role": "surgeon",
     "regions": {"focus": {"dataset": "brain", "transfer_function": "brain", "mode": "slice"}}}])");
  // The context defaults to volume with no dataset: it must be named or hidden.
  EXPECT_EQ(errorOf(doc).rfind("/users/0/regions/context: needs a dataset", 0), 0u) << errorOf(doc);
  const json hidden = json::parse(R"({"mode": "hidden"})");
  for (const char* r : {"context", "focus", "trace", "sculpt"})
    doc["users"][0]["regions"][r] = hidden;
  for (const char* r : {"context", "trace", "sculpt"}) doc["users"][1]["regions"][r] = hidden;
  const Scene s = sceneFromJson(doc, "/scenes", fakeLoader());
  ASSERT_EQ(s.users.size(), 2u);
  EXPECT_EQ(s.users[1].role, "surgeon");
  EXPECT_EQ(s.users[1].regions[Region::Focus].mode, Mode::Slice);
  EXPECT_EQ(sceneToJson(sceneFromJson(sceneToJson(s), "/scenes", fakeLoader())), sceneToJson(s));
}
