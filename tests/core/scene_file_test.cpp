// Scene files: round trip, and errors that name the JSON pointer of what is wrong; the dataset
// members (registration files, series, stack spacing, URLs, label tables) and what the loader
// carries besides frames.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>

#include "protocol/json_reader.h"
#include "renderer/core/presets.h"
#include "renderer/core/scene_file.h"
#include "renderer/core/transform_io.h"
#include "testkit/scenes.h"
#include "tests/core/io_test_writers.h"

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
    return LoadedDataset(std::move(frames));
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

namespace {

namespace fs = std::filesystem;

// A loader that records what it was asked for and answers with an 8^3 ramp.
struct RecordingLoader {
  std::vector<std::string> paths;
  std::vector<LoadOptions> options;
  LoadedDataset answer;
  DatasetLoader loader() {
    return [this](const fs::path& p, const LoadOptions& o) {
      paths.push_back(p.string());
      options.push_back(o);
      LoadedDataset d = answer;
      d.frames.push_back(test::makeVolume(8, [](int i, int, int) { return i * 10.0; }));
      return d;
    };
  }
};

// One dataset, every region hidden but the context.
json oneDataset(const json& dataset) {
  json doc = {{"datasets", {dataset}},
              {"transfer_functions", {{"tf", {{"preset", "mr-default"}, {"range", {0, 70}}}}}}};
  doc["regions"] = {{"context", {{"dataset", dataset.at("id")}, {"transfer_function", "tf"}}},
                    {"focus", {{"mode", "hidden"}}},
                    {"trace", {{"mode", "hidden"}}},
                    {"sculpt", {{"mode", "hidden"}}}};
  return doc;
}

std::string errorIn(const json& doc, const fs::path& base, const DatasetLoader& loader) {
  try {
    sceneFromJson(doc, base, loader);
  } catch (const SceneError& e) {
    return e.what();
  }
  return "(no error)";
}

void writeText(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

// Moving -> reference: 2x scale, 30 degrees about z, then (10, -20, 5) mm.
glm::dmat4 movingToReference() {
  const double c = std::cos(glm::radians(30.0)), s = std::sin(glm::radians(30.0));
  glm::dmat4 m(1.0);
  m[0] = {2 * c, 2 * s, 0, 0};
  m[1] = {-2 * s, 2 * c, 0, 0};
  m[2] = {0, 0, 2, 0};
  m[3] = {10, -20, 5, 1};
  return m;
}

bool near(const glm::dmat4& a, const glm::dmat4& b, double tol) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (std::fabs(a[c][r] - b[c][r]) > tol) return false;
  return true;
}

}  // namespace

TEST(SceneDataset, RegistrationFromAFileIsNamedAgainWhenSaved) {
  const fs::path dir = test::scratchDir("scene-registration");
  const glm::dmat4 m = movingToReference();
  writeText(dir / "reg.json", json{{"matrix", jsonMat4RowMajor(m)}}.dump());
  RecordingLoader rec;
  json doc = oneDataset({{"id", "pet"}, {"path", "pet.nii"}, {"registration", "reg.json"}});
  const Scene s = sceneFromJson(doc, dir, rec.loader());
  const Dataset& d = s.datasets[0];
  EXPECT_TRUE(near(d.registration, m, 1e-12));
  EXPECT_EQ(d.registrationFile, "reg.json");
  EXPECT_TRUE(rec.options[0].registrationFile.empty()) << "the scene applies it, not the loader";
  const glm::dvec3 p = glm::dvec3(d.worldFromVoxel(0) * glm::dvec4(0, 0, 0, 1));
  const glm::dvec3 want = glm::dvec3(m * d.frames[0]->worldFromVoxel * glm::dvec4(0, 0, 0, 1));
  EXPECT_NEAR(glm::length(p - want), 0.0, 1e-9);
  // Saved: the file's name (an edited scene still names it); loaded again: the same matrix.
  const json saved = sceneToJson(s);
  EXPECT_EQ(saved["datasets"][0]["registration"], "reg.json");
  const Scene again = sceneFromJson(saved, dir, rec.loader());
  EXPECT_EQ(again.datasets[0].registration, d.registration);
  EXPECT_EQ(sceneToJson(again), saved);
  // An inline matrix is still written as one.
  doc["datasets"][0]["registration"] = jsonMat4RowMajor(m);
  const json inlined = sceneToJson(sceneFromJson(doc, dir, rec.loader()));
  EXPECT_TRUE(inlined["datasets"][0]["registration"].is_array());
}

TEST(SceneDataset, RegistrationFromAnItkFile) {
  const fs::path dir = test::scratchDir("scene-registration-itk");
  // ITK maps fixed (reference) LPS points to moving ones: a pure translation by (1, 2, 3) mm in
  // LPS is (-1, -2, 3) in RAS, and inverted it moves the dataset by (1, 2, -3) RAS.
  writeText(dir / "reg.tfm",
            "#Insight Transform File V1.0\n#Transform 0\n"
            "Transform: AffineTransform_double_3_3\n"
            "Parameters: 1 0 0 0 1 0 0 0 1 1 2 3\nFixedParameters: 0 0 0\n");
  const Scene s = sceneFromJson(
      oneDataset({{"id", "a"}, {"path", "a.nii"}, {"registration", "reg.tfm"}}), dir, fakeLoader());
  EXPECT_TRUE(near(s.datasets[0].registration, loadTransform(dir / "reg.tfm"), 0.0));
  const glm::dvec3 t(s.datasets[0].registration[3]);
  EXPECT_NEAR(glm::length(t - glm::dvec3(1, 2, -3)), 0.0, 1e-12);
}

TEST(SceneDataset, RegistrationErrors) {
  const fs::path dir = test::scratchDir("scene-registration-errors");
  writeText(dir / "singular.json", "[[1,0,0,0],[0,0,0,0],[0,0,1,0],[0,0,0,1]]");
  writeText(dir / "huge.json", "[[1,0,0,0],[0,1,0,2e7],[0,0,1,0],[0,0,0,1]]");
  auto err = [&](const json& reg) {
    return errorIn(oneDataset({{"id", "a"}, {"path", "a.nii"}, {"registration", reg}}), dir,
                   fakeLoader());
  };
  EXPECT_EQ(
      err("missing.tfm").rfind("/datasets/0/registration: " + (dir / "missing.tfm").string(), 0),
      0u)
      << err("missing.tfm");
  EXPECT_EQ(err("singular.json").rfind("/datasets/0/registration: ", 0), 0u);
  EXPECT_NE(err("singular.json").find("singular.json"), std::string::npos) << err("singular.json");
  EXPECT_EQ(err("huge.json"),
            "/datasets/0/registration: registration entry (row 1, column 3) beyond 1e7");
  EXPECT_EQ(err(3),
            "/datasets/0/registration: expected a 4x4 matrix (rows) or the name of a "
            "transform file");
  EXPECT_EQ(err(""), "/datasets/0/registration: registration file name must not be empty");
}

TEST(SceneDataset, SeriesByUidOrIndex) {
  RecordingLoader rec;
  json doc = oneDataset({{"id", "ct"}, {"path", "ct/DICOMDIR"}, {"series", "1.2.840.99.7"}});
  Scene s = sceneFromJson(doc, "/scenes", rec.loader());
  EXPECT_EQ(rec.options.back().seriesUid, "1.2.840.99.7");
  EXPECT_FALSE(rec.options.back().seriesIndex);
  EXPECT_EQ(sceneToJson(s)["datasets"][0]["series"], "1.2.840.99.7");
  EXPECT_EQ(sceneToJson(sceneFromJson(sceneToJson(s), "/scenes", rec.loader())), sceneToJson(s));
  doc["datasets"][0]["series"] = 2;
  s = sceneFromJson(doc, "/scenes", rec.loader());
  EXPECT_EQ(rec.options.back().seriesIndex, 2);
  EXPECT_EQ(rec.options.back().seriesUid, "");
  EXPECT_EQ(sceneToJson(s)["datasets"][0]["series"], 2);
  // An extension-less path may be a DICOM file (the loader looks for its magic).
  doc["datasets"][0]["path"] = "ct/IM0001";
  EXPECT_NO_THROW(sceneFromJson(doc, "/scenes", rec.loader()));

  auto err = [&](const json& path, const json& series) {
    return errorIn(oneDataset({{"id", "a"}, {"path", path}, {"series", series}}), "/scenes",
                   rec.loader());
  };
  EXPECT_EQ(err("a.nii", "1.2.3"),
            "/datasets/0/series: only DICOM datasets have series (this path is a nifti file)");
  EXPECT_EQ(err("a.dcm", -1).rfind("/datasets/0/series: ", 0), 0u) << err("a.dcm", -1);
  EXPECT_EQ(err("a.dcm", true),
            "/datasets/0/series: expected a SeriesInstanceUID (string) or an index in the series "
            "listing (integer)");
  EXPECT_EQ(err("a.dcm", ""), "/datasets/0/series: series UID must not be empty");
  EXPECT_EQ(errorIn(oneDataset({{"id", "a"}, {"phantom", "sphere"}, {"series", 0}}), "/scenes",
                    rec.loader()),
            "/datasets/0/series: a phantom takes no \"series\" (it is a 1 mm grid)");
}

TEST(SceneDataset, UrlPathsAreKeptAsWritten) {
  RecordingLoader rec;
  const std::string url = "dicomweb://pacs.example:8042/dicom-web/studies/1.2.3";
  json doc = oneDataset({{"id", "ct"}, {"path", url}, {"series", "1.2.3.4"}});
  const Scene s = sceneFromJson(doc, "/scenes", rec.loader());
  ASSERT_EQ(rec.paths.size(), 1u);
  EXPECT_EQ(rec.paths[0], url) << "not joined to the scene directory";
  EXPECT_EQ(sceneToJson(s)["datasets"][0]["path"], url);
  doc["datasets"][0]["path"] = "dicomwebs://pacs.example/dicom-web/studies/9";
  sceneFromJson(doc, "/scenes", rec.loader());
  EXPECT_EQ(rec.paths.back(), "dicomwebs://pacs.example/dicom-web/studies/9");
  // A relative path is joined.
  sceneFromJson(oneDataset({{"id", "a"}, {"path", "x/a.nii"}}), "/scenes", rec.loader());
  EXPECT_EQ(rec.paths.back(), "/scenes/x/a.nii");
}

TEST(SceneDataset, ImageStackNeedsSpacingAndLoadsWithIt) {
  const fs::path dir = test::scratchDir("scene-stack");
  fs::create_directories(dir / "stack");
  // Three 6x4 8-bit slices, pixel (x, y) of slice k = 10 k + x.
  for (int k = 0; k < 3; ++k) {
    std::vector<std::uint8_t> px;
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 6; ++x) px.push_back(static_cast<std::uint8_t>(10 * k + x));
    auto out = OIIO::ImageOutput::create("png");
    ASSERT_TRUE(out);
    const fs::path p = dir / "stack" / ("slice" + std::to_string(k) + ".png");
    ASSERT_TRUE(out->open(p.string(), OIIO::ImageSpec(6, 4, 1, OIIO::TypeDesc::UINT8)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
  }
  json doc = oneDataset({{"id", "s"}, {"path", "stack"}});
  EXPECT_EQ(errorIn(doc, dir, defaultDatasetLoader()),
            "/datasets/0/path: an image stack carries no voxel spacing: give \"spacing\": [x, y, "
            "z] in mm");
  doc["datasets"][0]["spacing"] = {0.5, 0.75, 2.0};
  const Scene s = sceneFromJson(doc, dir, defaultDatasetLoader());
  const Volume& v = *s.datasets[0].frames[0];
  EXPECT_EQ(v.dims, glm::ivec3(6, 4, 3));
  const glm::dvec3 sp = v.spacing();
  EXPECT_NEAR(sp.x, 0.5, 1e-12);
  EXPECT_NEAR(sp.y, 0.75, 1e-12);
  EXPECT_NEAR(sp.z, 2.0, 1e-12);
  EXPECT_EQ(v.maxValue, 25.0f);
  const json saved = sceneToJson(s);
  EXPECT_EQ(saved["datasets"][0]["spacing"], json({0.5, 0.75, 2.0}));
  EXPECT_EQ(sceneToJson(sceneFromJson(saved, dir, defaultDatasetLoader())), saved);
  // Out of range, and refused where the file carries its own spacing.
  doc["datasets"][0]["spacing"] = {0.5, 0.0, 2.0};
  EXPECT_EQ(errorIn(doc, dir, defaultDatasetLoader()).rfind("/datasets/0/spacing/1: ", 0), 0u)
      << errorIn(doc, dir, defaultDatasetLoader());
  EXPECT_EQ(errorIn(oneDataset({{"id", "a"}, {"path", "a.nii.gz"}, {"spacing", {1, 1, 1}}}), dir,
                    fakeLoader()),
            "/datasets/0/spacing: only image stacks take a spacing (this path is a nifti file, "
            "which carries its own)");
  EXPECT_EQ(errorIn(oneDataset({{"id", "a"}, {"phantom", "sphere"}, {"spacing", {1, 1, 1}}}), dir,
                    fakeLoader()),
            "/datasets/0/spacing: a phantom takes no \"spacing\" (it is a 1 mm grid)");
}

TEST(SceneDataset, TheLoaderCarriesStudyAndLabels) {
  RecordingLoader rec;
  rec.answer.study.modality = "SEG";
  rec.answer.study.seriesInstanceUid = "1.2.3";
  LabelTable t = parseLabelTable("1 liver 200 100 50 255\n", "seg.ctbl");
  rec.answer.labels = std::make_shared<const LabelTable>(t);
  rec.answer.notes = {"loaded series 1.2.3"};
  const Scene s =
      sceneFromJson(oneDataset({{"id", "seg"}, {"path", "seg.dcm"}}), "/nonexistent", rec.loader());
  const Dataset& d = s.datasets[0];
  EXPECT_EQ(d.study, rec.answer.study);
  ASSERT_NE(d.labels, nullptr);
  EXPECT_EQ(*d.labels, t);
  EXPECT_EQ(d.notes, std::vector<std::string>{"loaded series 1.2.3"});
  // The file's own table is not a scene member: nothing is written for it.
  EXPECT_FALSE(sceneToJson(s)["datasets"][0].contains("labels"));
}

TEST(SceneDataset, LabelFilesGivenFoundBesideOrNone) {
  const fs::path dir = test::scratchDir("scene-labels");
  std::string lut(768, '\0');
  lut[5] = static_cast<char>(250);  // id 5: red 250
  writeText(dir / "atlas.nii.lut", lut);
  writeText(dir / "atlas.nii.txt", "5 Area_5 105\r\n6 Area_6 106\r\n");
  writeText(dir / "other.ctbl", "# Color table file other.ctbl\n5 five 1 2 3 255\n");
  RecordingLoader rec;
  rec.answer.labels = std::make_shared<const LabelTable>(parseLabelTable("5 x\n", "own.txt"));
  // Given: colours from the first file, names from the second; the loader's table is not used.
  json doc = oneDataset(
      {{"id", "a"}, {"path", "atlas.nii.gz"}, {"labels", {"atlas.nii.lut", "atlas.nii.txt"}}});
  Scene s = sceneFromJson(doc, dir, rec.loader());
  ASSERT_NE(s.datasets[0].labels, nullptr);
  EXPECT_EQ(s.datasets[0].labels->find(5)->name, "Area_5");
  EXPECT_EQ(int(s.datasets[0].labels->find(5)->r), 250);
  const json saved = sceneToJson(s);
  EXPECT_EQ(saved["datasets"][0]["labels"], json({"atlas.nii.lut", "atlas.nii.txt"}));
  EXPECT_EQ(sceneToJson(sceneFromJson(saved, dir, rec.loader())), saved);
  // One file as a string.
  doc["datasets"][0]["labels"] = "other.ctbl";
  s = sceneFromJson(doc, dir, rec.loader());
  EXPECT_EQ(s.datasets[0].labels->find(5)->name, "five");
  // [] loads none, not even those beside the volume.
  doc["datasets"][0]["labels"] = json::array();
  s = sceneFromJson(doc, dir, rec.loader());
  EXPECT_EQ(s.datasets[0].labels, nullptr);
  EXPECT_EQ(sceneToJson(s)["datasets"][0]["labels"], json::array());
  // Without the member: the loader's own table first ...
  doc["datasets"][0].erase("labels");
  s = sceneFromJson(doc, dir, rec.loader());
  EXPECT_EQ(s.datasets[0].labels->find(5)->name, "x");
  // ... else those found beside the volume, noted, and not written back.
  rec.answer.labels = nullptr;
  s = sceneFromJson(doc, dir, rec.loader());
  ASSERT_NE(s.datasets[0].labels, nullptr);
  EXPECT_EQ(s.datasets[0].labels->find(6)->name, "Area_6");
  EXPECT_EQ(s.datasets[0].notes,
            std::vector<std::string>{"labels from atlas.nii.lut, atlas.nii.txt (found beside the "
                                     "volume)"});
  EXPECT_FALSE(sceneToJson(s)["datasets"][0].contains("labels"));
  // A volume with nothing beside it has no table.
  s = sceneFromJson(oneDataset({{"id", "b"}, {"path", "b.nii.gz"}}), dir, rec.loader());
  EXPECT_EQ(s.datasets[0].labels, nullptr);
  EXPECT_TRUE(s.datasets[0].notes.empty());
}

TEST(SceneDataset, LabelFileErrors) {
  const fs::path dir = test::scratchDir("scene-labels-errors");
  writeText(dir / "dup.txt", "1 a 1 2 3 0\n1 b 1 2 3 0\n");
  writeText(dir / "short.lut", std::string(100, '\0'));
  writeText(dir / "bad.nii.txt", "1 Left Hippocampus\n");
  auto err = [&](const json& labels, const std::string& path = "a.nii") {
    json d = {{"id", "a"}, {"path", path}};
    if (!labels.is_null()) d["labels"] = labels;
    return errorIn(oneDataset(d), dir, fakeLoader());
  };
  EXPECT_EQ(err({"short.lut", "dup.txt"}),
            "/datasets/0/labels/0: " + (dir / "short.lut").string() +
                ": a mricron .lut holds 768 bytes (256 red, then 256 green, then 256 blue), this "
                "one 100");
  EXPECT_EQ(err(json::array({"dup.txt"})), "/datasets/0/labels/0: " + (dir / "dup.txt").string() +
                                               ":2: label id 1 given twice (first on line 1)");
  EXPECT_EQ(err("missing.lut"),
            "/datasets/0/labels: " + (dir / "missing.lut").string() + ": no such file");
  EXPECT_EQ(err(5), "/datasets/0/labels: expected a label file or an array of label files");
  EXPECT_EQ(err(json::array({5})).rfind("/datasets/0/labels/0: expected a string", 0), 0u)
      << err(json::array({5}));
  // A broken table found beside the volume says where it came from and how to skip it.
  EXPECT_EQ(err(nullptr, "bad.nii.gz"),
            "/datasets/0/path: " + (dir / "bad.nii.txt").string() +
                ":1: \"Hippocampus\" is not a whole number (the code) (a label table found beside "
                "the volume; \"labels\": [] loads none)");
  EXPECT_EQ(err(json::array(), "bad.nii.gz"), "(no error)");
}

TEST(SceneDataset, LabelsPresetTakesTheDatasetsTable) {
  const fs::path dir = test::scratchDir("scene-labels-tf");
  writeText(dir / "seg.ctbl",
            "# Color table file seg.ctbl\n0 Background 0 0 0 0\n1 artery 216 101 79 255\n");
  json doc = oneDataset({{"id", "seg"}, {"path", "seg.nii"}, {"labels", "seg.ctbl"}});
  doc["transfer_functions"]["tf"] = {{"preset", "labels"}, {"dataset", "seg"}};
  doc["transfer_functions"]["fixed"] = {{"preset", "labels"}};
  const Scene s = sceneFromJson(doc, dir, fakeLoader());
  const TransferFunction& tf = *s.findTransferFunction("tf");
  EXPECT_EQ(tf, labelTransferFunction(*s.datasets[0].labels));
  EXPECT_DOUBLE_EQ(tf.evaluate(1.0).r, 216 / 255.0);
  EXPECT_EQ(tf.evaluate(2.0), glm::dvec4(0.0)) << "absent from the table: transparent";
  EXPECT_EQ(*s.findTransferFunction("fixed"), transferFunctionPreset("labels", 0, 1));
  // Without a table the dataset's preset is the fixed one.
  doc["datasets"][0]["labels"] = json::array();
  const Scene plain = sceneFromJson(doc, dir, fakeLoader());
  EXPECT_EQ(*plain.findTransferFunction("tf"), transferFunctionPreset("labels", 0, 1));
  // The saved scene carries the resolved colours: the same pixels even without the table file.
  const json saved = sceneToJson(s);
  json copy = saved;
  copy["datasets"][0]["labels"] = json::array();
  EXPECT_EQ(*sceneFromJson(copy, dir, fakeLoader()).findTransferFunction("tf"), tf);
}
