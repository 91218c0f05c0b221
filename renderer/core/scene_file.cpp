#include "renderer/core/scene_file.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "protocol/json_reader.h"
#include "renderer/core/io/label_table_file.h"
#include "renderer/core/phantoms.h"
#include "renderer/core/presets.h"
#include "renderer/core/transform_io.h"

namespace lensroom {

using nlohmann::json;

LoadedDataset::LoadedDataset(LoadedVolume loaded)
    : frames(std::move(loaded.frames)),
      study(std::move(loaded.study)),
      notes(std::move(loaded.notes)) {}

DatasetLoader defaultDatasetLoader() {
  return [](const std::filesystem::path& path, const LoadOptions& options) {
    return LoadedDataset(loadVolume(path, options));
  };
}

namespace {

// Bounds on every number a scene holds, so that NaN, infinities and absurd magnitudes are refused
// with the field's JSON pointer instead of reaching a renderer (docs/scene-format.md).
// Coordinates: 10 km, the largest lens size; double keeps ~2e-9 mm there.
constexpr double kMaxCoordinateMm = 1e7;
// Data values (TF points, window/level): samples are floats, a point beyond can never be reached.
constexpr double kMaxDataValue = std::numeric_limits<float>::max();
// Times: 2^53 us (285 years) is exact as a double, and the difference of two never overflows.
constexpr std::int64_t kMaxTimeUs = std::int64_t{1} << 53;

glm::dvec3 coordinates(const JsonReader& r) {
  return r.vec3(-kMaxCoordinateMm, kMaxCoordinateMm);
}
std::int64_t timeUs(const JsonReader& r) {
  return r.integer(-kMaxTimeUs, kMaxTimeUs);
}
double dataValue(const JsonReader& r) {
  return r.number(-kMaxDataValue, kMaxDataValue);
}

// A registration: 4 rows of 4 bounded numbers, affine (last row 0 0 0 1: the renderers apply it to
// points with w = 1 and never divide).
glm::dmat4 registrationMatrix(const JsonReader& r) {
  auto rows = r.array(4, 4);
  glm::dmat4 m(1.0);
  for (int i = 0; i < 4; ++i) {
    auto cols = rows[static_cast<std::size_t>(i)].array(4, 4);
    for (int j = 0; j < 4; ++j) {
      m[j][i] = cols[static_cast<std::size_t>(j)].number(-kMaxCoordinateMm, kMaxCoordinateMm);
    }
  }
  if (m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 || m[3][3] != 1.0) {
    rows[3].fail("registration must be affine (last row 0, 0, 0, 1)");
  }
  return m;
}

const std::vector<std::string>& shapeNames() {
  static const std::vector<std::string> n = {"box", "cylinder", "sphere"};
  return n;
}
const std::vector<std::string>& modeNames() {
  static const std::vector<std::string> n = {"volume", "slice", "subvolume", "hidden"};
  return n;
}

std::array<bool, 3> bool3(const JsonReader& r) {
  auto a = r.array(3, 3);
  return {a[0].boolean(), a[1].boolean(), a[2].boolean()};
}

// Every parser merges onto an existing value: members that are present override, absent ones
// keep what was there (defaults, or what a preset set).
void parsePose(const JsonReader& r, Pose& p) {
  if (auto v = r.find("position")) p.position = coordinates(*v);
  if (auto v = r.find("orientation")) p.orientation = v->quaternion(kQuaternionTolerance);
}

void parseSolid(const JsonReader& r, Solid& s) {
  r.allowOnly({"shape", "position", "orientation", "size"});
  if (auto v = r.find("shape")) parseSolidShape(v->oneOf(shapeNames(), "shape"), &s.shape);
  parsePose(r, s.pose);
  if (auto v = r.find("size")) {
    s.size = v->vec3(1e-6, 1e7);
  }
}

void parseLens(const JsonReader& r, Lens& l) {
  r.allowOnly({"shape", "position", "orientation", "size", "enabled", "locks"});
  if (auto v = r.find("shape")) parseSolidShape(v->oneOf(shapeNames(), "shape"), &l.solid.shape);
  parsePose(r, l.solid.pose);
  if (auto v = r.find("size")) l.solid.size = v->vec3(1e-6, 1e7);
  if (auto v = r.find("enabled")) l.enabled = v->boolean();
  if (auto v = r.find("locks")) {
    v->allowOnly({"translation", "rotation"});
    if (auto t = v->find("translation")) l.locks.translation = bool3(*t);
    if (auto t = v->find("rotation")) l.locks.rotation = bool3(*t);
  }
}

void parseCamera(const JsonReader& r, Camera& c) {
  r.allowOnly({"projection", "eye", "target", "up", "fov_y_deg", "ortho_height_mm"});
  if (auto v = r.find("projection")) {
    c.projection = v->oneOf({"perspective", "orthographic"}, "projection") == "perspective"
                       ? Projection::Perspective
                       : Projection::Orthographic;
  }
  if (auto v = r.find("eye")) c.eye = coordinates(*v);
  if (auto v = r.find("target")) c.target = coordinates(*v);
  if (auto v = r.find("up")) c.up = coordinates(*v);
  if (auto v = r.find("fov_y_deg")) c.fovYDegrees = v->number(0.1, 179.0);
  if (auto v = r.find("ortho_height_mm")) c.orthoHeightMm = v->number(1e-6, 1e7);
  if (glm::length(c.target - c.eye) < 1e-9) r.fail("camera eye and target coincide");
  if (glm::length(glm::cross(c.target - c.eye, c.up)) < 1e-9 * glm::length(c.target - c.eye)) {
    r.fail("camera up is parallel to the view direction");
  }
}

void parseAssignment(const JsonReader& r, Assignment& a, const Scene& scene) {
  r.allowOnly({"dataset", "transfer_function", "mode", "slice_depth", "subvolume",
               "subvolume_from_history", "chromadepth", "shading", "slice_uses_tf",
               "window_level"});
  if (auto v = r.find("dataset")) {
    a.dataset = v->string();
    // "" means none (a hidden region needs no dataset).
    if (!a.dataset.empty() && scene.findDataset(a.dataset) == nullptr) {
      v->fail("unknown dataset \"" + a.dataset + "\"");
    }
  }
  if (auto v = r.find("transfer_function")) {
    a.transferFunction = v->string();
    if (!a.transferFunction.empty() && scene.findTransferFunction(a.transferFunction) == nullptr) {
      v->fail("unknown transfer function \"" + a.transferFunction + "\"");
    }
  }
  if (auto v = r.find("mode")) parseMode(v->oneOf(modeNames(), "mode"), &a.mode);
  if (auto v = r.find("slice_depth")) a.sliceDepth = v->number(0.0, 1.0);
  if (auto v = r.find("subvolume")) {
    auto s = v->array(2, 2);
    a.subvolumeFront = s[0].number(0.0, 1.0);
    a.subvolumeBack = s[1].number(0.0, 1.0);
  }
  if (auto v = r.find("subvolume_from_history")) a.subvolumeFromHistory = v->boolean();
  if (auto v = r.find("chromadepth")) a.chromadepth = v->boolean();
  if (auto v = r.find("shading")) a.shading = v->boolean();
  if (auto v = r.find("slice_uses_tf")) a.sliceUsesTf = v->boolean();
  if (auto v = r.find("window_level")) {
    auto s = v->array(2, 2);
    a.windowLevel.window = s[0].number(1e-12, kMaxDataValue);
    a.windowLevel.level = dataValue(s[1]);
  }
  if (a.mode != Mode::Hidden) {
    if (scene.findDataset(a.dataset) == nullptr) {
      r.fail("needs a dataset (mode " + std::string(modeName(a.mode)) + ")");
    }
    if (scene.findTransferFunction(a.transferFunction) == nullptr) {
      r.fail("needs a transfer function (mode " + std::string(modeName(a.mode)) + ")");
    }
  }
}

void parseRegions(const JsonReader& r, RegionSet& set, const Scene& scene) {
  r.allowOnly({"context", "focus", "trace", "sculpt", "context_clip", "trace_blend"});
  for (Region reg : {Region::Context, Region::Focus, Region::Trace, Region::Sculpt}) {
    if (auto v = r.find(regionName(reg))) parseAssignment(*v, set[reg], scene);
  }
  if (auto v = r.find("context_clip")) {
    if (v->raw().is_null()) {
      set.contextClip.reset();
    } else {
      Solid s = set.contextClip.value_or(Solid{});
      parseSolid(*v, s);
      set.contextClip = s;
    }
  }
  if (auto v = r.find("trace_blend")) {
    v->allowOnly({"w_user", "distance_weight", "distance_falloff_mm"});
    if (auto w = v->find("w_user")) set.traceBlend.wUser = w->number(0.0, 1.0);
    if (auto w = v->find("distance_weight")) set.traceBlend.distanceWeight = w->boolean();
    if (auto w = v->find("distance_falloff_mm"))
      set.traceBlend.distanceFalloffMm = w->number(1e-6, kMaxCoordinateMm);
  }
}

void parseHistory(const JsonReader& r, User& u) {
  r.allowOnly({"slice", "lens"});
  if (auto s = r.find("slice")) {
    s->allowOnly({"span_s", "entries"});
    if (auto v = s->find("span_s")) u.sliceHistory.spanUs = secondsToUs(v->number(0.0, 86400.0));
    if (auto v = s->find("entries")) {
      u.sliceHistory.entries.clear();
      for (const auto& e : v->array()) {
        auto p = e.array(2, 2);
        const TimeUs t = timeUs(p[0]);
        if (!u.sliceHistory.entries.empty() && t < u.sliceHistory.entries.back().t) {
          p[0].fail("slice history times must not decrease");
        }
        u.sliceHistory.entries.push_back({t, p[1].number(0.0, 1.0)});
      }
    }
  }
  if (auto l = r.find("lens")) {
    l->allowOnly({"span_s", "rate_hz", "paused", "paused_at_us", "enabled", "entries"});
    LensHistory& h = u.lensHistory;
    if (auto v = l->find("span_s")) h.spanUs = secondsToUs(v->number(0.0, 86400.0));
    if (auto v = l->find("rate_hz")) h.rateHz = v->number(1e-3, 1000.0);
    if (auto v = l->find("paused")) h.paused = v->boolean();
    if (auto v = l->find("paused_at_us")) h.pausedAt = timeUs(*v);
    if (auto v = l->find("enabled")) h.enabled = v->boolean();
    if (auto v = l->find("entries")) {
      h.entries.clear();
      for (const auto& e : v->array()) {
        e.allowOnly({"t_us", "position", "orientation"});
        PoseEntry pe;
        pe.t = timeUs(e.at("t_us"));
        if (!h.entries.empty() && pe.t < h.entries.back().t) {
          e.at("t_us").fail("lens history times must not decrease");
        }
        pe.pose.position = coordinates(e.at("position"));
        // Without an orientation the entry keeps the lens's (after any preset).
        pe.pose.orientation = e.find("orientation")
                                  ? e.at("orientation").quaternion(kQuaternionTolerance)
                                  : u.lens.solid.pose.orientation;
        h.entries.push_back(pe);
      }
    }
  }
}

void parseUser(const JsonReader& r, User& u, Scene& scene, bool topLevel) {
  if (!topLevel) {
    r.allowOnly({"id", "role", "preset", "lens", "camera", "viewport", "regions", "history",
                 "shows_lenses_of"});
    u.id = r.at("id").string();
    if (u.id.empty()) r.at("id").fail("user id must not be empty");
  }
  if (auto v = r.find("role")) u.role = v->string();
  if (auto v = r.find("camera")) parseCamera(*v, u.camera);
  if (auto v = r.find("viewport")) {
    v->allowOnly({"width", "height"});
    if (auto w = v->find("width")) u.viewport.width = static_cast<int>(w->integer(1, 16384));
    if (auto h = v->find("height")) u.viewport.height = static_cast<int>(h->integer(1, 16384));
  }
  scene.users.push_back(u);  // the preset edits it in place
  User* su = &scene.users.back();
  if (auto p = r.find("preset")) {
    p->allowOnly({"name", "context", "context_tf", "focus", "focus_tf"});
    const std::string name = p->at("name").string();
    if (findPreset(name) == nullptr) {
      std::vector<std::string> names;
      for (const auto& pi : presetList()) names.push_back(pi.name);
      p->at("name").oneOf(names, "preset");
    }
    PresetInputs in;
    in.contextDataset = p->at("context").string();
    in.contextTf = p->at("context_tf").string();
    in.focusDataset = p->find("focus") ? p->at("focus").string() : in.contextDataset;
    in.focusTf = p->find("focus_tf") ? p->at("focus_tf").string() : in.contextTf;
    for (const char* k : {"context", "focus"}) {
      if (auto d = p->find(k); d && scene.findDataset(d->string()) == nullptr) {
        d->fail("unknown dataset \"" + d->string() + "\"");
      }
    }
    for (const char* k : {"context_tf", "focus_tf"}) {
      if (auto d = p->find(k); d && scene.findTransferFunction(d->string()) == nullptr) {
        d->fail("unknown transfer function \"" + d->string() + "\"");
      }
    }
    applyPreset(scene, su->id, name, in);
  }
  if (auto v = r.find("lens")) parseLens(*v, su->lens);
  if (auto v = r.find("regions")) parseRegions(*v, su->regions, scene);
  if (auto v = r.find("history")) parseHistory(*v, *su);
  // Regions the file did not mention still need what their mode renders.
  for (Region reg : {Region::Context, Region::Focus, Region::Trace, Region::Sculpt}) {
    const Assignment& a = su->regions[reg];
    if (a.mode == Mode::Hidden) continue;
    const std::string where = r.pointer() + "/regions/" + regionName(reg);
    if (scene.findDataset(a.dataset) == nullptr) {
      throw JsonPathError(where, "needs a dataset (mode " + std::string(modeName(a.mode)) +
                                     "; name one or set mode \"hidden\")");
    }
    if (scene.findTransferFunction(a.transferFunction) == nullptr) {
      throw JsonPathError(where,
                          "needs a transfer function (mode " + std::string(modeName(a.mode)) + ")");
    }
  }
}

// "shows_lenses_of": "all" (every other user, in file order) or an array of other users' ids.
// Read after every user exists, since a user may name one listed after it.
void parseShownLenses(const JsonReader& r, User& u, const Scene& scene) {
  u.showsLensesOf.clear();
  if (r.raw().is_string()) {
    if (r.string() != "all") r.fail("expected \"all\" or an array of user ids");
    for (const User& other : scene.users) {
      if (other.id != u.id) u.showsLensesOf.push_back(other.id);
    }
    return;
  }
  if (!r.raw().is_array()) r.fail("expected \"all\" or an array of user ids");
  for (const auto& e : r.array()) {
    const std::string id = e.string();
    if (id == u.id) e.fail("a user does not list itself (its own lens is its focus)");
    if (scene.findUser(id) == nullptr) e.fail("unknown user \"" + id + "\"");
    if (std::find(u.showsLensesOf.begin(), u.showsLensesOf.end(), id) != u.showsLensesOf.end()) {
      e.fail("user \"" + id + "\" listed twice");
    }
    u.showsLensesOf.push_back(id);
  }
}

TransferFunction parseTransferFunction(const JsonReader& r, const Scene& scene) {
  r.allowOnly({"preset", "range", "dataset", "kind", "colour", "opacity", "labels", "other"});
  if (auto p = r.find("preset")) {
    double lo = 0.0, hi = 1.0;
    if (auto range = r.find("range")) {
      auto a = range->array(2, 2);
      lo = dataValue(a[0]);
      hi = dataValue(a[1]);
    }
    const Dataset* ds = nullptr;
    if (auto d = r.find("dataset")) {
      ds = scene.findDataset(d->string());
      if (ds == nullptr) d->fail("unknown dataset \"" + d->string() + "\"");
      if (!r.has("range")) {
        lo = ds->frames.front()->minValue;
        hi = ds->frames.front()->maxValue;
      }
    }
    const std::string name = p->oneOf(transferFunctionPresetNames(), "transfer function preset");
    // A label map's own table colours it; without one, the fixed colours.
    if (name == "labels" && ds != nullptr && ds->labels) return labelTransferFunction(*ds->labels);
    return transferFunctionPreset(name, lo, hi);
  }
  TransferFunction tf;
  const std::string kind = r.at("kind").oneOf({"piecewise", "labels"}, "transfer function kind");
  if (kind == "labels") {
    tf.kind = TransferFunction::Kind::Labels;
    for (const auto& e : r.at("labels").array()) {
      auto a = e.array(5, 5);
      tf.labels[a[0].integer()] = {a[1].number(0, 1), a[2].number(0, 1), a[3].number(0, 1),
                                   a[4].number(0, 1)};
    }
    if (auto o = r.find("other")) tf.otherLabel = o->vec4(0.0, 1.0);
    return tf;
  }
  for (const auto& e : r.at("colour").array(1)) {
    auto a = e.array(4, 4);
    const double v = dataValue(a[0]);
    if (!tf.colour.empty() && v < tf.colour.back().value) a[0].fail("values must not decrease");
    tf.colour.push_back({v, {a[1].number(0, 1), a[2].number(0, 1), a[3].number(0, 1)}});
  }
  for (const auto& e : r.at("opacity").array(1)) {
    auto a = e.array(2, 2);
    const double v = dataValue(a[0]);
    if (!tf.opacity.empty() && v < tf.opacity.back().value) a[0].fail("values must not decrease");
    tf.opacity.push_back({v, a[1].number(0, 1)});
  }
  return tf;
}

// "dicomweb://host/...": a URL, which the loader takes as written (never joined to the scene's
// directory). Any RFC 3986 scheme followed by "//".
bool isUrl(const std::string& path) {
  const std::size_t colon = path.find("://");
  if (colon == std::string::npos || colon == 0) return false;
  if (!std::isalpha(static_cast<unsigned char>(path[0]))) return false;
  for (std::size_t i = 1; i < colon; ++i) {
    const char c = path[i];
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '+' && c != '-' && c != '.') {
      return false;
    }
  }
  return true;
}

std::filesystem::path resolved(const std::string& path, const std::filesystem::path& baseDir) {
  std::filesystem::path p(path);
  return p.is_relative() && !isUrl(path) ? baseDir / p : p;
}

// The format a dataset's path names, for the members that only some formats take.
std::string datasetFormat(const std::string& written, const std::filesystem::path& p) {
  if (isUrl(written)) {
    return written.rfind("dicomweb://", 0) == 0 || written.rfind("dicomwebs://", 0) == 0 ? "dicom"
                                                                                         : "";
  }
  const std::string f = guessFormat(p);
  return f == "dicomweb" ? "dicom" : f;
}

std::string formatWords(const std::string& format) {
  if (format == "dicom") return "DICOM data";
  if (format == "stack") return "an image stack";
  if (format.empty()) return "a file of no known format";
  return "a " + format + " file";
}

// "labels": a file or a list of files, relative to the scene's directory, merged in order.
std::shared_ptr<const LabelTable> parseLabels(const JsonReader& r,
                                              const std::filesystem::path& baseDir, Dataset& d) {
  std::vector<JsonReader> items;
  if (r.raw().is_string()) {
    items.push_back(r);
  } else if (r.raw().is_array()) {
    items = r.array(0, 16);
  } else {
    r.fail("expected a label file or an array of label files");
  }
  d.labelsGiven = true;
  if (items.empty()) return nullptr;  // [] : no table, not even one found beside the volume
  LabelTable table;
  for (const auto& item : items) {
    const std::string file = item.string();
    if (file.empty()) item.fail("label file name must not be empty");
    d.labelFiles.push_back(file);
    try {
      mergeLabelTable(table, loadLabelTable(resolved(file, baseDir)));
    } catch (const std::exception& e) {
      item.fail(e.what());
    }
  }
  return std::make_shared<const LabelTable>(std::move(table));
}

Dataset parseDataset(const JsonReader& r, const std::filesystem::path& baseDir,
                     const DatasetLoader& loader) {
  r.allowOnly({"id", "path", "phantom", "phantom_size", "registration", "frame", "all_frames",
               "frame_rate_hz", "start_us", "loop", "series", "spacing", "labels"});
  Dataset d;
  d.id = r.at("id").string();
  if (d.id.empty()) r.at("id").fail("dataset id must not be empty");
  if (auto v = r.find("registration")) {
    if (v->raw().is_string()) {
      // A file (JSON matrix or ITK .tfm/.txt, transform_io.h), named again when saved.
      d.registrationFile = v->string();
      if (d.registrationFile.empty()) v->fail("registration file name must not be empty");
      try {
        d.registration = loadTransform(resolved(d.registrationFile, baseDir));
      } catch (const std::exception& e) {
        v->fail(e.what());
      }
      // The same bound as an inline matrix's entries.
      for (int c = 0; c < 4; ++c) {
        for (int row = 0; row < 4; ++row) {
          if (std::fabs(d.registration[c][row]) > kMaxCoordinateMm) {
            v->fail("registration entry (row " + std::to_string(row) + ", column " +
                    std::to_string(c) + ") beyond 1e7");
          }
        }
      }
    } else if (v->raw().is_array()) {
      d.registration = registrationMatrix(*v);
    } else {
      v->fail("expected a 4x4 matrix (rows) or the name of a transform file");
    }
    if (std::fabs(glm::determinant(d.registration)) < 1e-12) v->fail("registration is singular");
  }
  if (auto v = r.find("frame")) d.frame = static_cast<int>(v->integer(0, 1 << 20));
  if (auto v = r.find("all_frames")) d.allFrames = v->boolean();
  if (auto v = r.find("frame_rate_hz")) d.frameRateHz = v->number(1e-6, 1e4);
  if (auto v = r.find("start_us")) d.startUs = timeUs(*v);
  if (auto v = r.find("loop")) d.loop = v->boolean();
  if (auto v = r.find("series")) {
    if (v->raw().is_string()) {
      d.seriesUid = v->string();
      if (d.seriesUid.empty()) v->fail("series UID must not be empty");
    } else if (v->raw().is_number()) {
      d.seriesIndex = static_cast<int>(v->integer(0, 1 << 20));
    } else {
      v->fail("expected a SeriesInstanceUID (string) or an index in the series listing (integer)");
    }
  }
  // 1 um to 10 m: the spacings of microscopy to whole-body stacks, all well inside the bounds on
  // coordinates.
  if (auto v = r.find("spacing")) d.spacing = v->vec3(1e-3, 1e4);
  const bool hasPath = r.has("path"), hasPhantom = r.has("phantom");
  if (hasPath == hasPhantom) r.fail("a dataset needs exactly one of \"path\" and \"phantom\"");
  if (auto v = r.find("labels")) d.labels = parseLabels(*v, baseDir, d);
  if (hasPhantom) {
    d.phantom = r.at("phantom").string();
    for (const char* k : {"series", "spacing"}) {
      if (r.has(k))
        r.at(k).fail("a phantom takes no \"" + std::string(k) + "\" (it is a 1 mm grid)");
    }
    if (auto v = r.find("phantom_size")) d.phantomSize = static_cast<int>(v->integer(8, 1024));
    try {
      d.frames.push_back(std::make_shared<const Volume>(phantoms::make(d.phantom, d.phantomSize)));
    } catch (const std::exception& e) {
      r.at("phantom").fail(e.what());
    }
    return d;
  }
  d.path = r.at("path").string();
  if (d.path.empty()) r.at("path").fail("dataset path must not be empty");
  const std::filesystem::path p = resolved(d.path, baseDir);
  const std::string format = datasetFormat(d.path, p);
  if (auto v = r.find("series"); v && format != "dicom" && !format.empty()) {
    v->fail("only DICOM datasets have series (this path is " + formatWords(format) + ")");
  }
  if (auto v = r.find("spacing"); v && format != "stack") {
    v->fail("only image stacks take a spacing (this path is " + formatWords(format) +
            ", which carries its own)");
  }
  if (format == "stack" && !d.spacing) {
    r.at("path").fail("an image stack carries no voxel spacing: give \"spacing\": [x, y, z] in mm");
  }
  LoadOptions opt;
  opt.frame = d.frame;
  opt.allFrames = d.allFrames;
  opt.seriesUid = d.seriesUid;
  opt.seriesIndex = d.seriesIndex;
  opt.stackSpacing = d.spacing;
  LoadedDataset loaded;
  try {
    loaded = loader(p, opt);
  } catch (const std::exception& e) {
    r.at("path").fail(e.what());
  }
  if (loaded.frames.empty()) r.at("path").fail("the file holds no volume");
  for (auto& f : loaded.frames) d.frames.push_back(std::make_shared<const Volume>(std::move(f)));
  d.study = std::move(loaded.study);
  d.notes = std::move(loaded.notes);
  if (!d.labelsGiven) {
    if (loaded.labels) {
      d.labels = std::move(loaded.labels);
    } else if (!isUrl(d.path)) {
      const auto found = labelFilesBeside(p);
      if (!found.empty()) {
        try {
          d.labels = std::make_shared<const LabelTable>(loadLabelTables(found));
        } catch (const std::exception& e) {
          r.at("path").fail(std::string(e.what()) +
                            " (a label table found beside the volume; \"labels\": [] loads none)");
        }
        std::string names;
        for (const auto& f : found) names += (names.empty() ? "" : ", ") + f.filename().string();
        d.notes.push_back("labels from " + names + " (found beside the volume)");
      }
    }
  }
  return d;
}

void parseLighting(const JsonReader& r, Lighting& l) {
  r.allowOnly({"ambient", "diffuse", "specular", "shininess", "lights"});
  if (auto v = r.find("ambient")) l.ambient = v->number(0, 10);
  if (auto v = r.find("diffuse")) l.diffuse = v->number(0, 10);
  if (auto v = r.find("specular")) l.specular = v->number(0, 10);
  if (auto v = r.find("shininess")) l.shininess = v->number(0, 1e4);
  if (auto v = r.find("lights")) {
    l.lights.clear();
    for (const auto& e : v->array(0, 16)) {
      e.allowOnly({"direction_view", "colour"});
      Light light;
      if (auto d = e.find("direction_view")) {
        light.directionView = coordinates(*d);
        if (glm::length(light.directionView) < 1e-12) d->fail("light direction must not be zero");
      }
      if (auto c = e.find("colour")) light.colour = c->vec3(0, 100);
      l.lights.push_back(light);
    }
  }
}

json solidJson(const Solid& s) {
  return {{"shape", solidShapeName(s.shape)},
          {"position", jsonVec3(s.pose.position)},
          {"orientation", jsonQuaternion(s.pose.orientation)},
          {"size", jsonVec3(s.size)}};
}

json assignmentJson(const Assignment& a) {
  return {{"dataset", a.dataset},
          {"transfer_function", a.transferFunction},
          {"mode", modeName(a.mode)},
          {"slice_depth", a.sliceDepth},
          {"subvolume", {a.subvolumeFront, a.subvolumeBack}},
          {"subvolume_from_history", a.subvolumeFromHistory},
          {"chromadepth", a.chromadepth},
          {"shading", a.shading},
          {"slice_uses_tf", a.sliceUsesTf},
          {"window_level", {a.windowLevel.window, a.windowLevel.level}}};
}

json userJson(const User& u) {
  json j;
  j["role"] = u.role;
  const Camera& c = u.camera;
  j["camera"] = {
      {"projection", c.projection == Projection::Perspective ? "perspective" : "orthographic"},
      {"eye", jsonVec3(c.eye)},
      {"target", jsonVec3(c.target)},
      {"up", jsonVec3(c.up)},
      {"fov_y_deg", c.fovYDegrees},
      {"ortho_height_mm", c.orthoHeightMm}};
  j["viewport"] = {{"width", u.viewport.width}, {"height", u.viewport.height}};
  json lens = solidJson(u.lens.solid);
  lens["enabled"] = u.lens.enabled;
  lens["locks"] = {{"translation", u.lens.locks.translation}, {"rotation", u.lens.locks.rotation}};
  j["lens"] = lens;
  json regions;
  for (Region r : {Region::Context, Region::Focus, Region::Trace, Region::Sculpt}) {
    regions[regionName(r)] = assignmentJson(u.regions[r]);
  }
  regions["context_clip"] =
      u.regions.contextClip ? solidJson(*u.regions.contextClip) : json(nullptr);
  regions["trace_blend"] = {{"w_user", u.regions.traceBlend.wUser},
                            {"distance_weight", u.regions.traceBlend.distanceWeight},
                            {"distance_falloff_mm", u.regions.traceBlend.distanceFalloffMm}};
  j["regions"] = regions;
  json slice = json::array();
  for (const auto& e : u.sliceHistory.entries) slice.push_back({e.t, e.depth});
  json lensEntries = json::array();
  for (const auto& e : u.lensHistory.entries) {
    lensEntries.push_back({{"t_us", e.t},
                           {"position", jsonVec3(e.pose.position)},
                           {"orientation", jsonQuaternion(e.pose.orientation)}});
  }
  const LensHistory& h = u.lensHistory;
  if (!u.showsLensesOf.empty()) j["shows_lenses_of"] = u.showsLensesOf;
  j["history"] = {
      {"slice", {{"span_s", static_cast<double>(u.sliceHistory.spanUs) / 1e6}, {"entries", slice}}},
      {"lens",
       {{"span_s", static_cast<double>(h.spanUs) / 1e6},
        {"rate_hz", h.rateHz},
        {"paused", h.paused},
        {"paused_at_us", h.pausedAt},
        {"enabled", h.enabled},
        {"entries", lensEntries}}}};
  return j;
}

json tfJson(const TransferFunction& tf) {
  if (tf.kind == TransferFunction::Kind::Labels) {
    json labels = json::array();
    for (const auto& [id, c] : tf.labels) labels.push_back({id, c.r, c.g, c.b, c.a});
    return {{"kind", "labels"}, {"labels", labels}, {"other", jsonVec4(tf.otherLabel)}};
  }
  json colour = json::array(), opacity = json::array();
  for (const auto& p : tf.colour) colour.push_back({p.value, p.rgb.r, p.rgb.g, p.rgb.b});
  for (const auto& p : tf.opacity) opacity.push_back({p.value, p.alpha});
  return {{"kind", "piecewise"}, {"colour", colour}, {"opacity", opacity}};
}

}  // namespace

Scene sceneFromJson(const json& doc, const std::filesystem::path& baseDir,
                    const DatasetLoader& loader) {
  try {
    JsonReader root(doc);
    root.allowOnly({"format", "version", "description", "datasets", "transfer_functions", "time",
                    "sculpt", "lighting", "background", "opacity_reference_mm", "preset_name",
                    "users", "role", "preset", "lens", "camera", "viewport", "regions", "history"});
    if (auto v = root.find("format"); v && v->string() != "lensroom-scene") {
      v->fail("expected \"lensroom-scene\"");
    }
    if (auto v = root.find("version")) v->integer(1, 1);
    Scene scene;
    for (const auto& d : root.at("datasets").array(1)) {
      Dataset ds = parseDataset(d, baseDir, loader);
      if (scene.findDataset(ds.id) != nullptr)
        d.at("id").fail("duplicate dataset id \"" + ds.id + "\"");
      scene.datasets.push_back(std::move(ds));
    }
    if (auto tfs = root.find("transfer_functions")) {
      for (const auto& k : tfs->keys()) {
        scene.transferFunctions[k] = parseTransferFunction(tfs->at(k), scene);
      }
    }
    if (auto v = root.find("time")) {
      v->allowOnly({"now_us"});
      if (auto n = v->find("now_us")) scene.nowUs = timeUs(*n);
    }
    if (auto v = root.find("lighting")) parseLighting(*v, scene.lighting);
    if (auto v = root.find("background")) scene.background = v->vec3(0.0, 1.0);
    if (auto v = root.find("opacity_reference_mm")) scene.opacityReferenceMm = v->number(1e-6, 1e6);
    if (auto v = root.find("sculpt")) {
      v->allowOnly({"method", "saved"});
      if (auto m = v->find("method")) {
        const std::string name = m->oneOf({"exact", "parity-float", "field"}, "sculpt method");
        scene.sculpt.method = name == "exact"          ? SculptMethod::Exact
                              : name == "parity-float" ? SculptMethod::ParityFloat
                                                       : SculptMethod::Field;
      }
      if (auto s = v->find("saved")) {
        for (const auto& e : s->array()) {
          Solid solid;
          parseSolid(e, solid);
          scene.sculpt.saved.push_back(solid);
        }
      }
    }
    if (auto users = root.find("users")) {
      for (const char* k : {"role", "preset", "lens", "camera", "viewport", "regions", "history"}) {
        if (root.has(k)) root.at(k).fail("with \"users\", per-user members go inside each user");
      }
      const auto list = users->array(1);
      for (const auto& u : list) {
        if (scene.findUser(u.at("id").string()) != nullptr) u.at("id").fail("duplicate user id");
        User fresh;
        parseUser(u, fresh, scene, false);
      }
      for (std::size_t i = 0; i < list.size(); ++i) {
        if (auto v = list[i].find("shows_lenses_of")) parseShownLenses(*v, scene.users[i], scene);
      }
    } else {
      User u;
      parseUser(root, u, scene, true);
    }
    if (auto v = root.find("preset_name")) scene.presetName = v->string();
    const std::string problem = scene.validate();
    if (!problem.empty()) throw SceneError("/: " + problem);
    return scene;
  } catch (const JsonPathError& e) {
    throw SceneError(e.what());
  } catch (const std::invalid_argument& e) {
    throw SceneError(std::string("/: ") + e.what());
  }
}

Scene loadSceneFile(const std::filesystem::path& path, const DatasetLoader& loader) {
  std::ifstream in(path);
  if (!in) throw SceneError(path.string() + ": cannot open the scene file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw SceneError(path.string() + ": not valid JSON: " + e.what());
  }
  try {
    return sceneFromJson(doc, path.parent_path(), loader);
  } catch (const SceneError& e) {
    throw SceneError(path.string() + ": " + e.what());
  }
}

json sceneToJson(const Scene& s) {
  json j;
  j["format"] = "lensroom-scene";
  j["version"] = 1;
  json ds = json::array();
  for (const auto& d : s.datasets) {
    json e = {{"id", d.id}};
    if (!d.phantom.empty()) {
      e["phantom"] = d.phantom;
      if (d.phantomSize != 0) e["phantom_size"] = d.phantomSize;
    } else {
      e["path"] = d.path;
    }
    if (!d.registrationFile.empty()) {
      e["registration"] = d.registrationFile;
    } else {
      e["registration"] = jsonMat4RowMajor(d.registration);
    }
    if (!d.seriesUid.empty()) e["series"] = d.seriesUid;
    if (d.seriesIndex) e["series"] = *d.seriesIndex;
    if (d.spacing) e["spacing"] = jsonVec3(*d.spacing);
    if (d.labelsGiven) e["labels"] = d.labelFiles;
    e["frame"] = d.frame;
    e["all_frames"] = d.allFrames;
    e["frame_rate_hz"] = d.frameRateHz;
    e["start_us"] = d.startUs;
    e["loop"] = d.loop;
    ds.push_back(e);
  }
  j["datasets"] = ds;
  json tfs = json::object();
  for (const auto& [id, tf] : s.transferFunctions) tfs[id] = tfJson(tf);
  j["transfer_functions"] = tfs;
  j["time"] = {{"now_us", s.nowUs}};
  json saved = json::array();
  for (const auto& so : s.sculpt.saved) saved.push_back(solidJson(so));
  j["sculpt"] = {{"method", s.sculpt.method == SculptMethod::Exact         ? "exact"
                            : s.sculpt.method == SculptMethod::ParityFloat ? "parity-float"
                                                                           : "field"},
                 {"saved", saved}};
  json lights = json::array();
  for (const auto& l : s.lighting.lights) {
    lights.push_back(
        {{"direction_view", jsonVec3(l.directionView)}, {"colour", jsonVec3(l.colour)}});
  }
  j["lighting"] = {{"ambient", s.lighting.ambient},
                   {"diffuse", s.lighting.diffuse},
                   {"specular", s.lighting.specular},
                   {"shininess", s.lighting.shininess},
                   {"lights", lights}};
  j["background"] = jsonVec3(s.background);
  j["opacity_reference_mm"] = s.opacityReferenceMm;
  if (!s.presetName.empty()) j["preset_name"] = s.presetName;
  if (s.users.size() == 1 && s.users[0].id == "main") {
    const json uj = userJson(s.users[0]);
    for (auto it = uj.begin(); it != uj.end(); ++it) j[it.key()] = it.value();
  } else {
    json users = json::array();
    for (const auto& u : s.users) {
      json uj = userJson(u);
      uj["id"] = u.id;
      users.push_back(uj);
    }
    j["users"] = users;
  }
  return j;
}

void saveSceneFile(const std::filesystem::path& path, const Scene& scene) {
  std::ofstream out(path);
  if (!out) throw SceneError(path.string() + ": cannot write the scene file");
  out << sceneToJson(scene).dump(2) << "\n";
  if (!out) throw SceneError(path.string() + ": write failed");
}

}  // namespace lensroom
