// `lensroom-serve PATH...`: the scene built from the data alone (renderer/core/auto_scene.h,
// server/data_scene.h), on Debian's default data (data/default, ./lensroom data) and volumes made
// in memory; and a real server started that way, tried as a new user would: no scene file.
#include <gtest/gtest.h>

#include <fstream>

#include "renderer/core/auto_scene.h"
#include "renderer/core/io/load.h"
#include "renderer/core/scene_file.h"
#include "server/data_scene.h"
#include "testkit/server_process.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path defaultData(const std::string& name) {
  return sourceDir() / "data/default" / name;
}

#define DEFAULT_DATA_OR_SKIP(var, name)   \
  const fs::path var = defaultData(name); \
  if (!fs::exists(var)) LENSROOM_SKIP_OR_FAIL_IN_CI(var << " missing (./lensroom data)")

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("lensroom-data-scene-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Volume ramp(glm::ivec3 dims, float lo, float step) {
  Volume v;
  v.dims = dims;
  v.voxels.resize(v.voxelCount());
  for (std::size_t i = 0; i < v.voxels.size(); ++i) v.voxels[i] = lo + step * float(i);
  v.updateRange();
  return v;
}

const json& tfOf(const json& doc, const std::string& id) {
  return doc["transfer_functions"][id];
}

TEST(AutoScene, ModalityFromTheDicomTagThenTheData) {
  Volume ct = ramp({10, 10, 10}, -1000.0f, 3.0f);  // -1000 .. 1997 HU
  Volume mr = ramp({10, 10, 10}, 0.0f, 1.0f);
  Volume labels;
  labels.dims = {4, 4, 4};
  labels.voxels = std::vector<float>(64, 0.0f);
  for (int i = 0; i < 64; i += 3) labels.voxels[std::size_t(i)] = float(1 + i % 5);
  labels.updateRange();
  AutoDataset d;
  d.role = AutoRole::Context;
  d.path = "head.nii.gz";
  d.volume = &ct;
  EXPECT_EQ(autoModality(d), "CT");
  d.volume = &mr;
  EXPECT_EQ(autoModality(d), "MR");
  d.study.modality = "CT";  // the tag wins over the values
  EXPECT_EQ(autoModality(d), "CT");
  d.study.modality = "PT";
  EXPECT_EQ(autoModality(d), "PT");
  d.study = {};
  d.path = "/x/PET.nii";  // PET cannot be told from MR by its values: its name says it
  EXPECT_EQ(autoModality(d), "PT");
  d.path = "focus.nii";
  d.role = AutoRole::Focus;
  d.volume = &labels;
  EXPECT_EQ(autoModality(d), "labels");
  d.role = AutoRole::Context;  // a context is never shown as labels unless it says so
  EXPECT_EQ(autoModality(d), "MR");
  d.role = AutoRole::Labels;
  EXPECT_EQ(autoModality(d), "labels");
}

TEST(AutoScene, IdsFromFileNamesAreUnique) {
  EXPECT_EQ(autoDatasetId("/data/ch2.nii.gz", {}), "ch2");
  EXPECT_EQ(autoDatasetId("/data/T1 Weighted.nii", {}), "t1-weighted");
  EXPECT_EQ(autoDatasetId("/a/T1.nii", {"t1"}), "t1-2");
  EXPECT_EQ(autoDatasetId("/a/T1.nii", {"t1", "t1-2"}), "t1-3");
  EXPECT_EQ(autoDatasetId("/dicom/series7/", {}), "series7");
}

TEST(AutoScene, PercentilesAreOverTheSamplesAboveTheBackground) {
  // 0 (background) then 1 .. 999: the 1st and 99.5th percentiles of 1..999.
  const Volume v = ramp({10, 10, 10}, 0.0f, 1.0f);
  const glm::dvec2 r = percentileRange(v, 0.01, 0.995);
  EXPECT_EQ(r.x, 1.0 + std::floor(0.01 * 998));
  EXPECT_EQ(r.y, 1.0 + std::floor(0.995 * 998));
  Volume flat = ramp({4, 4, 4}, 7.0f, 0.0f);
  EXPECT_EQ(percentileRange(flat, 0.01, 0.995), glm::dvec2(7.0, 8.0));
}

TEST(DataScene, OneMrVolumeIsContextAndFocusFramedByTheCamera) {
  DEFAULT_DATA_OR_SKIP(ch2, "ch2.nii.gz");
  server::DataSceneArgs args;
  args.paths = {ch2.string()};
  const server::DataScene s = server::sceneFromData(args, defaultDatasetLoader());
  ASSERT_EQ(s.scene.datasets.size(), 1u);
  const json& doc = s.document;
  EXPECT_EQ(tfOf(doc, "ch2")["preset"], "mr-default");
  EXPECT_EQ(tfOf(doc, "ch2-focus")["preset"], "mr-brain");
  const Volume& v = *s.scene.datasets[0].frames[0];
  const glm::dvec2 r = percentileRange(v, 0.01, 0.995);
  EXPECT_EQ(tfOf(doc, "ch2")["range"], json::array({r.x, r.y}));
  // The camera looks at the volume's centre, from far enough to see all of it.
  const WorldBounds b = worldBounds(v);
  const Camera& cam = s.scene.users.at(0).camera;
  const glm::dvec3 centre = 0.5 * (b.lo + b.hi);
  EXPECT_LT(glm::length(cam.target - centre), 1e-9);
  const double radius = 0.5 * glm::length(b.hi - b.lo);
  EXPECT_GT(glm::length(cam.eye - cam.target), radius);
  for (int c = 0; c < 8; ++c) {  // every corner inside the view cone
    const glm::dvec3 p((c & 1) ? b.hi.x : b.lo.x, (c & 2) ? b.hi.y : b.lo.y,
                       (c & 4) ? b.hi.z : b.lo.z);
    const glm::dvec3 toP = glm::normalize(p - cam.eye), fwd = glm::normalize(cam.target - cam.eye);
    EXPECT_GT(glm::dot(toP, fwd), std::cos(glm::radians(0.5 * cam.fovYDegrees))) << c;
  }
  EXPECT_EQ(s.scene.users.at(0).regions[Region::Focus].dataset, "ch2");
}

TEST(DataScene, CtByHounsfieldRangesAndTheCameraFramesTheUnion) {
  DEFAULT_DATA_OR_SKIP(cranium, "Cranium.inv3");
  DEFAULT_DATA_OR_SKIP(ch2, "ch2bet.nii.gz");
  server::DataSceneArgs args;
  args.paths = {cranium.string(), ch2.string()};
  const server::DataScene s = server::sceneFromData(args, defaultDatasetLoader());
  EXPECT_EQ(tfOf(s.document, "cranium")["preset"], "ct-bone");
  EXPECT_EQ(tfOf(s.document, "ch2bet")["preset"], "mr-brain");
  EXPECT_EQ(s.scene.users.at(0).regions[Region::Focus].dataset, "ch2bet");
  EXPECT_EQ(s.scene.users.at(0).regions[Region::Context].dataset, "cranium");
  glm::dvec3 lo(1e30), hi(-1e30);
  for (const auto& d : s.scene.datasets) {
    const WorldBounds b = worldBounds(*d.frames[0]);
    lo = glm::min(lo, b.lo);
    hi = glm::max(hi, b.hi);
  }
  EXPECT_LT(glm::length(s.scene.users.at(0).camera.target - 0.5 * (lo + hi)), 1e-9);
  ASSERT_EQ(s.notes.size(), 2u);
  EXPECT_NE(s.notes[0].find("(CT)"), std::string::npos) << s.notes[0];
}

TEST(DataScene, ALabelMapIsTheFocusWithItsColourTable) {
  DEFAULT_DATA_OR_SKIP(ch2, "ch2.nii.gz");
  DEFAULT_DATA_OR_SKIP(brodmann, "brodmann.nii.gz");
  server::DataSceneArgs args;
  args.paths = {ch2.string()};
  args.labels = brodmann.string();
  const server::DataScene s = server::sceneFromData(args, defaultDatasetLoader());
  EXPECT_EQ(tfOf(s.document, "brodmann")["preset"], "labels");
  EXPECT_EQ(tfOf(s.document, "brodmann")["dataset"], "brodmann");
  EXPECT_EQ(s.scene.users.at(0).regions[Region::Focus].dataset, "brodmann");
  EXPECT_EQ(s.scene.transferFunctions.at("brodmann").kind, TransferFunction::Kind::Labels);
  EXPECT_NE(s.notes.back().find("its colour table"), std::string::npos) << s.notes.back();
}

TEST(DataScene, RegistrationsByIdPathOrNumberAndClearErrors) {
  DEFAULT_DATA_OR_SKIP(ch2, "ch2.nii.gz");
  DEFAULT_DATA_OR_SKIP(bet, "ch2bet.nii.gz");
  const fs::path dir = tempDir("reg");
  std::ofstream(dir / "shift.json") << R"({"matrix": [[1,0,0,12],[0,1,0,0],[0,0,1,-3],[0,0,0,1]]})";
  for (const std::string& name : std::vector<std::string>{"ch2bet", bet.string(), "2"}) {
    server::DataSceneArgs args;
    args.paths = {ch2.string(), bet.string()};
    args.registrations = {name + "=" + (dir / "shift.json").string()};
    const server::DataScene s = server::sceneFromData(args, defaultDatasetLoader());
    EXPECT_EQ(s.scene.datasets[0].registration, glm::dmat4(1.0)) << name;
    EXPECT_EQ(s.scene.datasets[1].registration[3], glm::dvec4(12, 0, -3, 1)) << name;
  }
  server::DataSceneArgs bad;
  bad.paths = {ch2.string()};
  bad.registrations = {"brain=" + (dir / "shift.json").string()};
  EXPECT_THROW(
      {
        try {
          server::sceneFromData(bad, defaultDatasetLoader());
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(
              std::string(e.what()).find("no dataset brain (datasets: ch2, or their number 1..1)"),
              std::string::npos)
              << e.what();
          throw;
        }
      },
      std::invalid_argument);
  bad.registrations = {"ch2"};
  EXPECT_THROW(server::sceneFromData(bad, defaultDatasetLoader()), std::invalid_argument);
  bad.registrations = {};
  bad.focus = bet.string();
  bad.paths = {ch2.string(), bet.string()};
  EXPECT_THROW(server::sceneFromData(bad, defaultDatasetLoader()), std::invalid_argument);
}

TEST(DataScene, TheWrittenSceneLoadsBackToTheSameScene) {
  DEFAULT_DATA_OR_SKIP(ch2, "ch2.nii.gz");
  DEFAULT_DATA_OR_SKIP(brodmann, "brodmann.nii.gz");
  const fs::path dir = tempDir("write");
  server::DataSceneArgs args;
  args.paths = {ch2.string()};
  args.labels = brodmann.string();
  fs::create_directories(dir / "reg");
  std::ofstream(dir / "reg/shift.json")
      << R"({"matrix": [[1,0,0,2],[0,1,0,3],[0,0,1,4],[0,0,0,1]]})";
  args.registrations = {"brodmann=" + (dir / "reg/shift.json").string()};
  const server::DataScene s = server::sceneFromData(args, defaultDatasetLoader());
  server::writeSceneDocument(dir / "mine.json", s.document);
  const json written = json::parse(readFile(dir / "mine.json"));
  EXPECT_TRUE(fs::path(written["datasets"][0]["path"].get<std::string>()).is_relative());
  EXPECT_EQ(written["datasets"][1]["registration"], "reg/shift.json");
  const Scene back = loadSceneFile(dir / "mine.json");
  EXPECT_EQ(back.datasets[1].registration[3], glm::dvec4(2, 3, 4, 1));
  json a = sceneToJson(s.scene), b = sceneToJson(back);
  for (json* doc : {&a, &b}) {
    for (auto& d : (*doc)["datasets"]) {  // absolute there, relative here
      d.erase("path");
      d.erase("registration");
    }
  }
  EXPECT_EQ(a, b);
}

// A real lensroom-serve started with nothing but two files, tried as a new user would: it lists
// the datasets and sends a frame.
TEST(DataScene, ServeWithPathsServesTheDataOnARealSocket) {
  DEFAULT_DATA_OR_SKIP(ch2, "ch2.nii.gz");
  DEFAULT_DATA_OR_SKIP(brodmann, "brodmann.nii.gz");
  const fs::path dir = tempDir("serve");
  const json cfg = {{"listen", {{"address", "127.0.0.1"}, {"port", 0}}},
                    {"users",
                     {{{"id", "rad"},
                       {"name", "Radiologist"},
                       {"role", "radiologist"},
                       {"token", "token-radiologist-0001"}}}},
                    {"renderer", "cpu"}};
  std::ofstream(dir / "config.json") << cfg.dump();
  const fs::path serve =
      fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin/lensroom-serve";
  // A registration before the PATH takes one value: the PATH stays the context.
  std::ofstream(dir / "shift.json") << R"({"matrix": [[1,0,0,5],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})";
  ServerProcess proc(serve,
                     {"--config", (dir / "config.json").string(), "--registration",
                      "brodmann=" + (dir / "shift.json").string(), ch2.string(), "--labels",
                      brodmann.string(), "--write-scene", (dir / "built.json").string()},
                     dir / "server.log");
  ASSERT_GT(proc.port(), 0) << proc.output();
  EXPECT_NE(proc.output().find("scene: built from the data"), std::string::npos);
  ASSERT_TRUE(fs::exists(dir / "built.json"));
  EXPECT_EQ(json::parse(readFile(dir / "built.json"))["datasets"][1]["registration"], "shift.json");
  TestClient rad(proc.port());
  const json w = rad.hello("token-radiologist-0001");
  ASSERT_EQ(w["datasets"].size(), 2u) << w.dump();
  EXPECT_EQ(w["datasets"][0]["id"], "ch2");
  EXPECT_EQ(w["datasets"][1]["id"], "brodmann");
  rad.send({{"type", "viewport"}, {"width", 64}, {"height", 64}});
  rad.send({{"type", "subscribe"}, {"views", {"self"}}});
  EXPECT_TRUE(rad.waitFrame([](const Frame&) { return true; }, std::chrono::seconds(60)));
}

fs::path serveBinary() {
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin/lensroom-serve";
}

// A config with a radiologist and an observer; patient information for `patientRoles` only.
fs::path writeConfig(const fs::path& dir, const json& patientRoles) {
  const json cfg = {{"listen", {{"address", "127.0.0.1"}, {"port", 0}}},
                    {"users",
                     {{{"id", "rad"}, {"role", "radiologist"}, {"token", "token-radiologist-0001"}},
                      {{"id", "obs"}, {"role", "observer"}, {"token", "token-observer-00001"}}}},
                    {"renderer", "cpu"},
                    {"patient_info_roles", patientRoles}};
  std::ofstream(dir / "config.json") << cfg.dump();
  return dir / "config.json";
}

const json* userIn(const json& state, const std::string& id) {
  for (const auto& u : state["users"]) {
    if (u["id"] == id) return &u;
  }
  return nullptr;
}

// Who is on the screen: a DICOM series' patient and study reach the roles allowed to see them, and
// nobody else.
TEST(DataScene, ThePatientGoesOnlyToTheRolesAllowedToSeeIt) {
  const fs::path ct5n =
      "/usr/lib/python3/dist-packages/pydicom/data/test_files/dicomdirtests/98892001/CT5N";
  if (!fs::exists(ct5n)) LENSROOM_SKIP_OR_FAIL_IN_CI(ct5n << " missing (python3-pydicom)");
  const fs::path dir = tempDir("patient");
  ServerProcess proc(serveBinary(),
                     {"--config", writeConfig(dir, {"radiologist"}).string(), ct5n.string()},
                     dir / "server.log");
  ASSERT_GT(proc.port(), 0) << proc.output();
  TestClient rad(proc.port()), obs(proc.port());
  const json w = rad.hello("token-radiologist-0001");
  // The values of CT5N (tests/core/io_dicom_test.cpp, read with pydicom).
  ASSERT_TRUE(w.contains("study")) << w.dump();
  EXPECT_EQ(w["study"]["patient"]["name"], "Doe^Peter");
  EXPECT_EQ(w["study"]["patient"]["id"], "98890234");
  EXPECT_EQ(w["study"]["patient"]["study_date"], "20010101");
  ASSERT_EQ(w["study"]["series"].size(), 1u);
  EXPECT_EQ(w["study"]["series"][0]["modality"], "CT");
  EXPECT_EQ(w["study"]["series"][0]["series_description"], "SmartScore - Gated 0.5 sec");
  const json o = obs.hello("token-observer-00001");
  EXPECT_FALSE(o.contains("study")) << o.dump();
  EXPECT_EQ(o.dump().find("Doe^Peter"), std::string::npos);
}

// The label under the lens centre, in the state every client gets: moved onto a voxel of a known
// Brodmann area, the state names that area's id.
TEST(DataScene, TheStateNamesTheLabelUnderTheLensCentre) {
  DEFAULT_DATA_OR_SKIP(ch2, "ch2.nii.gz");
  DEFAULT_DATA_OR_SKIP(brodmann, "brodmann.nii.gz");
  // A voxel inside an area, away from its edges: its 3x3x3 neighbourhood has one id.
  const Volume v = loadVolume(brodmann).frames.at(0);
  glm::ivec3 at(-1);
  for (int k = 1; k + 1 < v.dims.z && at.x < 0; k += 3) {
    for (int j = 1; j + 1 < v.dims.y && at.x < 0; j += 3) {
      for (int i = 1; i + 1 < v.dims.x && at.x < 0; i += 3) {
        const float id = v.at(i, j, k);
        if (id <= 0) continue;
        bool same = true;
        for (int n = 0; n < 27 && same; ++n)
          same = v.at(i + n % 3 - 1, j + n / 3 % 3 - 1, k + n / 9 - 1) == id;
        if (same) at = {i, j, k};
      }
    }
  }
  ASSERT_GE(at.x, 0);
  const int want = static_cast<int>(v.at(at.x, at.y, at.z));
  const glm::dvec3 p(v.worldFromVoxel * glm::dvec4(glm::dvec3(at), 1.0));
  const fs::path dir = tempDir("label");
  ServerProcess proc(serveBinary(),
                     {"--config", writeConfig(dir, json::array()).string(), ch2.string(),
                      "--labels", brodmann.string()},
                     dir / "server.log");
  ASSERT_GT(proc.port(), 0) << proc.output();
  TestClient rad(proc.port()), obs(proc.port());
  const json w = rad.hello("token-radiologist-0001");
  EXPECT_FALSE(w.contains("study"));  // NIfTI carries no patient
  const json* u = userIn(w["state"], "rad");
  ASSERT_NE(u, nullptr);
  ASSERT_TRUE(u->contains("label")) << u->dump();
  EXPECT_EQ((*u)["label"]["dataset"], "brodmann");
  obs.hello("token-observer-00001");
  rad.send({{"type", "lens_pose"}, {"position", {p.x, p.y, p.z}}, {"orientation", {1, 0, 0, 0}}});
  // Every client's state follows, the observer's too (the bird's-eye view's HUD).
  for (TestClient* c : {&rad, &obs}) {
    const auto st = c->waitText([&](const json& j) {
      if (j.value("type", "") != "state") return false;
      const json* r = userIn(j, "rad");
      return r && r->contains("label") && (*r)["label"]["id"] == want;
    });
    EXPECT_TRUE(st) << "no state naming label " << want;
  }
}

TEST(DataScene, BadCommandLinesAreRefused) {
  const fs::path serve = serveBinary();
  const fs::path dir = tempDir("usage");
  ServerProcess both(serve, {"--scene", "x.json", "y.nii"}, dir / "both.log",
                     std::chrono::seconds(20));
  EXPECT_EQ(both.port(), 0);
  EXPECT_NE(both.output().find("give either --scene or PATH..., not both"), std::string::npos)
      << both.output();
  ServerProcess missing(serve, {"--port", "0", (dir / "nothing.nii.gz").string()},
                        dir / "missing.log", std::chrono::seconds(20));
  EXPECT_EQ(missing.port(), 0);
  EXPECT_NE(missing.output().find("nothing.nii.gz"), std::string::npos) << missing.output();
}

}  // namespace
}  // namespace lensroom::test
