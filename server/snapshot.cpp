// Session snapshots (issue 8): Session::snapshotJson() and Session::restoreSnapshot().
//
// The scene part is a scene file (renderer/core/scene_file.h) whose users are the session's lens
// users plus one reserved user, "__birdseye", carrying the bird's-eye camera and viewport; the
// session extras (undo and redo stacks, lens control) sit beside it. A scene file normalises
// quaternions on loading, so a restored session may differ from the original in the last bit of
// a quaternion: the journal records every restore (a restore marker) and a replay makes the same
// round trip at the same record, so replays stay bit-exact (docs/journal-format.md).
#include <stdexcept>

#include "protocol/json_reader.h"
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

Solid solidFrom(const nlohmann::json& j) {
  Solid s;
  if (!parseSolidShape(j.at("shape").get<std::string>(), &s.shape)) {
    throw std::runtime_error("snapshot: unknown solid shape " + j.at("shape").dump());
  }
  const auto& p = j.at("position");
  const auto& q = j.at("orientation");
  const auto& z = j.at("size");
  s.pose.position = {p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>()};
  s.pose.orientation = glm::dquat(q.at(0).get<double>(), q.at(1).get<double>(), q.at(2).get<double>(),
                                  q.at(3).get<double>());
  s.size = {z.at(0).get<double>(), z.at(1).get<double>(), z.at(2).get<double>()};
  return s;
}

}  // namespace

nlohmann::json Session::snapshotJson() const {
  Scene copy = scene_;
  User b = scene_.users.front();
  b.id = kBirdseyeUserId;
  b.role = "observer";
  b.camera = birdseyeCamera_;
  b.viewport = birdseyeViewport_;
  copy.users.push_back(std::move(b));
  nlohmann::json control = nlohmann::json::object();
  for (const auto& [id, la] : authority_) {
    control[id] = {{"controller", la.controller ? nlohmann::json(*la.controller) : nlohmann::json(nullptr)},
                   {"depth_only", la.depthOnly}};
  }
  auto ops = [](const std::vector<SculptOp>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& op : v) {
      nlohmann::json solids = nlohmann::json::array();
      for (const auto& s : op.solids) solids.push_back(solidDoc(s));
      a.push_back({{"kind", op.kind == SculptOp::Kind::Save ? "save" : "clear"}, {"solids", std::move(solids)}});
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

void Session::restoreSnapshot(const nlohmann::json& doc, const std::filesystem::path& baseDir) {
  Scene scene = sceneFromJson(doc.at("scene"), baseDir);
  const User* b = scene.findUser(kBirdseyeUserId);
  if (b == nullptr) throw std::runtime_error("snapshot: no bird's-eye camera");
  const Camera birdCamera = b->camera;
  const Viewport birdViewport = b->viewport;
  std::erase_if(scene.users, [](const User& u) { return u.id == kBirdseyeUserId; });
  if (scene.users.size() != scene_.users.size()) {
    throw std::runtime_error("snapshot: " + std::to_string(scene.users.size()) + " lens users, the session has " +
                             std::to_string(scene_.users.size()));
  }
  for (std::size_t i = 0; i < scene.users.size(); ++i) {
    if (scene.users[i].id != scene_.users[i].id || scene.users[i].role != scene_.users[i].role) {
      throw std::runtime_error("snapshot: lens user " + std::to_string(i) + " is \"" + scene.users[i].id + "\" (" +
                               scene.users[i].role + "), the session's is \"" + scene_.users[i].id + "\" (" +
                               scene_.users[i].role + ")");
    }
  }
  std::map<std::string, LensAuthority> authority;
  for (const auto& [id, la] : authority_) {
    const auto& c = doc.at("control").at(id);
    LensAuthority out;
    if (!c.at("controller").is_null()) {
      out.controller = c.at("controller").get<std::string>();
      if (user(*out.controller) == nullptr) throw std::runtime_error("snapshot: unknown controller " + *out.controller);
    }
    out.depthOnly = c.at("depth_only").get<bool>();
    authority[id] = out;
  }
  auto ops = [](const nlohmann::json& a) {
    std::vector<SculptOp> v;
    for (const auto& o : a) {
      SculptOp op;
      const std::string kind = o.at("kind").get<std::string>();
      if (kind != "save" && kind != "clear") throw std::runtime_error("snapshot: unknown sculpt op " + kind);
      op.kind = kind == "save" ? SculptOp::Kind::Save : SculptOp::Kind::Clear;
      for (const auto& s : o.at("solids")) op.solids.push_back(solidFrom(s));
      if (op.kind == SculptOp::Kind::Save && op.solids.size() != 1) {
        throw std::runtime_error("snapshot: a save op holds " + std::to_string(op.solids.size()) + " solids");
      }
      v.push_back(std::move(op));
    }
    return v;
  };
  std::vector<SculptOp> undo = ops(doc.at("undo")), redo = ops(doc.at("redo"));
  std::vector<Solid> saved;
  for (const auto& s : doc.at("sculpt_saved")) saved.push_back(solidFrom(s));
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
