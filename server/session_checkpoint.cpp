// Session checkpoints: Session::checkpointJson() and Session::restoreCheckpoint().
//
// The scene part is a scene file (renderer/core/scene_file.h) whose users are the session's lens
// users plus one reserved user, "__birdseye", carrying the bird's-eye camera and viewport; the
// session extras (undo and redo stacks, lens control) sit beside it. A scene file normalises
// quaternions on loading, so a restored session may differ from the original in the last bit of
// a quaternion: the journal records every restore (a restore marker) and a replay makes the same
// round trip at the same record, so replays stay bit-exact (docs/journal-format.md).
#include <cmath>
#include <stdexcept>

#include <glm/gtc/quaternion.hpp>

#include "protocol/json_reader.h"
#include "protocol/messages.h"
#include "renderer/core/scene_file.h"
#include "server/session.h"

namespace lensroom::server {

namespace {

nlohmann::json solidDoc(const Solid& s) {
  // Exact doubles (nlohmann writes the shortest round-trip form) and no normalisation on reading.
  const glm::dquat& q = s.pose.orientation;
  return {{"shape", solidShapeName(s.shape)},
          {"position", {s.pose.position.x, s.pose.position.y, s.pose.position.z}},
          {"orientation", {q.w, q.x, q.y, q.z}},
          {"size", {s.size.x, s.size.y, s.size.z}}};
}

// Checkpoints are read back like client messages: a hostile or damaged file is refused with what
// was wrong, never trusted into the session.
constexpr double kMaxCheckpointCoordMm = 1e5;
constexpr double kMaxCheckpointSizeMm = 1e4;
constexpr double kUnitQuatTolerance = 1e-3;

double finiteAt(const nlohmann::json& a, std::size_t i, const std::string& where) {
  if (!a.is_array() || i >= a.size() || !a[i].is_number()) {
    throw std::runtime_error("snapshot: " + where + ": not a number");
  }
  const double v = a[i].get<double>();
  if (!std::isfinite(v)) throw std::runtime_error("snapshot: " + where + ": not finite");
  return v;
}

Solid solidFrom(const nlohmann::json& j, const std::string& where) {
  Solid s;
  if (!j.is_object() || !j.contains("shape") || !j["shape"].is_string() ||
      !parseSolidShape(j["shape"].get<std::string>(), &s.shape)) {
    throw std::runtime_error("snapshot: " + where + "/shape: unknown solid shape " +
                             (j.is_object() && j.contains("shape")
                                  ? protocol::quoteClient(j["shape"].dump())
                                  : "(none)"));
  }
  for (const char* m : {"position", "orientation", "size"}) {
    if (!j.contains(m) || !j[m].is_array() ||
        j[m].size() != (std::string(m) == "orientation" ? 4u : 3u)) {
      throw std::runtime_error("snapshot: " + where + "/" + m + ": wrong length");
    }
  }
  const auto& p = j["position"];
  const auto& q = j["orientation"];
  const auto& z = j["size"];
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string at = where + "/position/" + std::to_string(i);
    const double v = finiteAt(p, i, at);
    if (std::abs(v) > kMaxCheckpointCoordMm)
      throw std::runtime_error("snapshot: " + at + ": beyond 1e5 mm");
    s.pose.position[static_cast<int>(i)] = v;
  }
  s.pose.orientation = glm::dquat(
      finiteAt(q, 0, where + "/orientation/0"), finiteAt(q, 1, where + "/orientation/1"),
      finiteAt(q, 2, where + "/orientation/2"), finiteAt(q, 3, where + "/orientation/3"));
  const double norm = glm::length(s.pose.orientation);
  if (!(std::abs(norm - 1.0) <= kUnitQuatTolerance)) {
    throw std::runtime_error("snapshot: " + where + "/orientation: not a unit quaternion (norm " +
                             std::to_string(norm) + ")");
  }
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string at = where + "/size/" + std::to_string(i);
    const double v = finiteAt(z, i, at);
    if (!(v > 0.0 && v <= kMaxCheckpointSizeMm))
      throw std::runtime_error("snapshot: " + at + ": not in (0, 1e4] mm");
    s.size[static_cast<int>(i)] = v;
  }
  return s;
}

std::vector<Solid> solidsFrom(const nlohmann::json& a, const std::string& where) {
  if (!a.is_array()) throw std::runtime_error("snapshot: " + where + ": not an array");
  if (a.size() > kMaxSculptPoses) {
    throw std::runtime_error("snapshot: " + where + ": " + std::to_string(a.size()) +
                             " solids, more than " + std::to_string(kMaxSculptPoses));
  }
  std::vector<Solid> out;
  out.reserve(a.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    out.push_back(solidFrom(a[i], where + "/" + std::to_string(i)));
  return out;
}

}  // namespace

nlohmann::json Session::checkpointJson() const {
  Scene copy = scene_;
  User b = scene_.users.front();
  b.id = kBirdseyeUserId;
  b.role = "observer";
  b.camera = birdseyeCamera_;
  b.viewport = birdseyeViewport_;
  copy.users.push_back(std::move(b));
  nlohmann::json control = nlohmann::json::object();
  for (const auto& [id, la] : authority_) {
    control[id] = {
        {"controller", la.controller ? nlohmann::json(*la.controller) : nlohmann::json(nullptr)},
        {"depth_only", la.depthOnly}};
  }
  auto ops = [](const std::vector<SculptOp>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& op : v) {
      nlohmann::json solids = nlohmann::json::array();
      for (const auto& s : op.solids) solids.push_back(solidDoc(s));
      a.push_back({{"kind", op.kind == SculptOp::Kind::Save ? "save" : "clear"},
                   {"solids", std::move(solids)}});
    }
    return a;
  };
  // The saved solids again, exactly (the scene file's copy is normalised on loading).
  nlohmann::json saved = nlohmann::json::array();
  for (const auto& s : scene_.sculpt.saved) saved.push_back(solidDoc(s));
  return {{"scene", sceneToJson(copy)},
          {"control", std::move(control)},
          {"sculpt_saved", std::move(saved)},
          {"undo", ops(undo_)},
          {"redo", ops(redo_)}};
}

void Session::restoreCheckpoint(const nlohmann::json& doc, const std::filesystem::path& baseDir) {
  if (!doc.is_object()) throw std::runtime_error("snapshot: not an object");
  for (const char* m : {"scene", "control", "sculpt_saved", "undo", "redo"}) {
    if (!doc.contains(m)) throw std::runtime_error(std::string("snapshot: no ") + m);
  }
  // The datasets are the session's own (a checkpoint never changes them): taken from memory, not
  // read again, so a restore needs neither the files nor a PACS's credentials, and costs no I/O.
  // A dataset the session does not hold (a snapshot of another scene) is loaded from its file.
  const DatasetLoader fromSession = [this, &baseDir](const std::filesystem::path& path,
                                                     const LoadOptions& o) {
    for (const Dataset& d : scene_.datasets) {
      if (d.path.empty()) continue;  // a phantom
      const std::filesystem::path written(d.path);
      const bool url = d.path.find("://") != std::string::npos;
      const std::filesystem::path at = written.is_relative() && !url ? baseDir / written : written;
      if (at != path || d.frame != o.frame || d.allFrames != o.allFrames ||
          d.seriesUid != o.seriesUid || d.seriesIndex != o.seriesIndex ||
          d.spacing != o.stackSpacing)
        continue;
      LoadedDataset same;
      for (const auto& f : d.frames) same.frames.push_back(*f);
      same.study = d.study;
      if (!d.labelsGiven) same.labels = d.labels;  // as found beside it then
      return same;
    }
    return defaultDatasetLoader()(path, o);
  };
  Scene scene = sceneFromJson(doc.at("scene"), baseDir, fromSession);
  const User* b = scene.findUser(kBirdseyeUserId);
  if (b == nullptr) throw std::runtime_error("snapshot: no bird's-eye camera");
  const Camera birdCamera = b->camera;
  const Viewport birdViewport = b->viewport;
  std::erase_if(scene.users, [](const User& u) { return u.id == kBirdseyeUserId; });
  if (scene.users.size() != scene_.users.size()) {
    throw std::runtime_error("snapshot: " + std::to_string(scene.users.size()) +
                             " lens users, the session has " + std::to_string(scene_.users.size()));
  }
  for (std::size_t i = 0; i < scene.users.size(); ++i) {
    if (!protocol::isValidUserId(scene.users[i].id)) {
      throw std::runtime_error("snapshot: lens user " + std::to_string(i) + ": user id " +
                               protocol::quoteClient(scene.users[i].id) + " is not " +
                               protocol::kUserIdRule);
    }
    if (scene.users[i].id != scene_.users[i].id || scene.users[i].role != scene_.users[i].role) {
      throw std::runtime_error("snapshot: lens user " + std::to_string(i) + " is " +
                               protocol::quoteClient(scene.users[i].id) + " (" +
                               protocol::quoteClient(scene.users[i].role) +
                               "), the session's is \"" + scene_.users[i].id + "\" (" +
                               scene_.users[i].role + ")");
    }
  }
  const auto& control = doc.at("control");
  if (!control.is_object()) throw std::runtime_error("snapshot: /control: not an object");
  std::map<std::string, LensAuthority> authority;
  for (const auto& [id, la] : authority_) {
    if (!control.contains(id))
      throw std::runtime_error("snapshot: /control: no entry for \"" + id + "\"");
    const auto& c = control.at(id);
    if (!c.is_object() || !c.contains("controller") || !c.contains("depth_only") ||
        !c["depth_only"].is_boolean()) {
      throw std::runtime_error("snapshot: /control/" + id + ": needs controller and depth_only");
    }
    LensAuthority out;
    if (!c.at("controller").is_null()) {
      if (!c["controller"].is_string())
        throw std::runtime_error("snapshot: /control/" + id + "/controller: not a user id");
      out.controller = c.at("controller").get<std::string>();
      if (user(*out.controller) == nullptr) {
        throw std::runtime_error("snapshot: /control/" + id + "/controller: unknown user " +
                                 protocol::quoteClient(*out.controller));
      }
    }
    out.depthOnly = c.at("depth_only").get<bool>();
    authority[id] = out;
  }
  auto ops = [](const nlohmann::json& a, const std::string& where) {
    if (!a.is_array()) throw std::runtime_error("snapshot: " + where + ": not an array");
    std::vector<SculptOp> v;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const auto& o = a[i];
      const std::string at = where + "/" + std::to_string(i);
      if (!o.is_object() || !o.contains("kind") || !o["kind"].is_string() ||
          !o.contains("solids")) {
        throw std::runtime_error("snapshot: " + at + ": needs kind and solids");
      }
      SculptOp op;
      const std::string kind = o.at("kind").get<std::string>();
      if (kind != "save" && kind != "clear") {
        throw std::runtime_error("snapshot: " + at + ": unknown sculpt op " +
                                 protocol::quoteClient(kind));
      }
      op.kind = kind == "save" ? SculptOp::Kind::Save : SculptOp::Kind::Clear;
      op.solids = solidsFrom(o.at("solids"), at + "/solids");
      if (op.kind == SculptOp::Kind::Save && op.solids.size() != 1) {
        throw std::runtime_error("snapshot: " + at + ": a save op holds " +
                                 std::to_string(op.solids.size()) + " solids (one)");
      }
      if (op.kind == SculptOp::Kind::Clear && op.solids.empty()) {
        throw std::runtime_error(
            "snapshot: " + at +
            ": a clear op holds no solids (only a non-empty region is cleared)");
      }
      v.push_back(std::move(op));
    }
    return v;
  };
  std::vector<SculptOp> undo = ops(doc.at("undo"), "/undo"), redo = ops(doc.at("redo"), "/redo");
  std::vector<Solid> saved = solidsFrom(doc.at("sculpt_saved"), "/sculpt_saved");
  // The stacks must be what apply() could have left: undoing every op from the top down, and
  // redoing every op, never pops an empty region or passes kMaxSculptPoses (Session::applySculpt
  // would pop an empty vector otherwise). Counts are enough: solids are checked above.
  std::size_t count = saved.size();
  for (std::size_t i = undo.size(); i-- > 0;) {
    const std::string at = "/undo/" + std::to_string(i);
    if (undo[i].kind == SculptOp::Kind::Save) {
      if (count == 0)
        throw std::runtime_error("snapshot: " + at + ": a save to undo, but no saved pose is left");
      --count;
    } else {
      if (count != 0) {
        throw std::runtime_error("snapshot: " + at + ": a clear to undo, but " +
                                 std::to_string(count) + " poses were saved after it");
      }
      count = undo[i].solids.size();
    }
  }
  count = saved.size();
  for (std::size_t i = redo.size(); i-- > 0;) {
    const std::string at = "/redo/" + std::to_string(i);
    if (redo[i].kind == SculptOp::Kind::Save) {
      if (++count > kMaxSculptPoses) {
        throw std::runtime_error("snapshot: " + at + ": a redo past " +
                                 std::to_string(kMaxSculptPoses) + " poses");
      }
    } else {
      if (count != redo[i].solids.size()) {
        throw std::runtime_error("snapshot: " + at + ": a clear of " +
                                 std::to_string(redo[i].solids.size()) + " poses to redo over " +
                                 std::to_string(count));
      }
      count = 0;
    }
  }
  scene.sculpt.saved = std::move(saved);
  // Everything parsed: only now does the session change (a bad document changes nothing).
  scene_ = std::move(scene);
  birdseyeCamera_ = birdCamera;
  birdseyeViewport_ = birdViewport;
  authority_ = std::move(authority);
  undo_ = std::move(undo);
  redo_ = std::move(redo);
}

}  // namespace lensroom::server
