#include "server/session.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "protocol/json_reader.h"
#include "protocol/version.h"
#include "renderer/core/presets.h"

namespace lensroom::server {

using protocol::ErrorCode;
using protocol::ProtocolError;

namespace {

// A nudge component below this counts as zero when checking locks: a micron (or a microradian)
// is far below any tracker's or mouse's resolution, and far above the 1e-16 rounding left when a
// local axis is rotated into world coordinates.
constexpr double kLockEpsilon = 1e-6;

nlohmann::json solidJson(const Solid& s) {
  return {{"shape", solidShapeName(s.shape)}, {"position", jsonVec3(s.pose.position)},
          {"orientation", jsonQuaternion(s.pose.orientation)}, {"size", jsonVec3(s.size)}};
}

nlohmann::json cameraJson(const Camera& c) {
  return {{"projection", c.projection == Projection::Perspective ? "perspective" : "orthographic"},
          {"eye", jsonVec3(c.eye)},
          {"target", jsonVec3(c.target)},
          {"up", jsonVec3(c.up)},
          {"fov_y_deg", c.fovYDegrees},
          {"ortho_height_mm", c.orthoHeightMm}};
}

nlohmann::json bool3(const std::array<bool, 3>& b) { return {b[0], b[1], b[2]}; }

bool usesAnimatedDataset(const Scene& s, const RegionSet& r) {
  for (const auto& a : r.assignment) {
    if (a.mode == Mode::Hidden) continue;
    const Dataset* d = s.findDataset(a.dataset);
    if (d != nullptr && d->frames.size() > 1) return true;
  }
  return false;
}

// True while what `owner`'s lens shows changes with time alone: a 4D focus dataset playing, or
// the sub-volume shrinking until its oldest and newest entries meet.
bool lensAnimates(const Scene& s, const User& owner, TimeUs t) {
  if (!owner.lens.enabled) return false;
  const Assignment& f = owner.regions[Region::Focus];
  if (f.mode != Mode::Hidden) {
    const Dataset* d = s.findDataset(f.dataset);
    if (d != nullptr && d->frames.size() > 1) return true;
  }
  const auto sub = owner.sliceHistory.subvolume(t);
  return sub && sub->first != sub->second;
}

}  // namespace

Session::Session(Scene scene, std::vector<SessionUser> users, AuthorityTable table)
    : users_(std::move(users)), table_(std::move(table)) {
  if (scene.users.empty()) throw std::invalid_argument("the scene has no user to copy");
  std::set<std::string> ids, tokens;
  for (const auto& u : users_) {
    if (u.id.empty() || u.id == protocol::kBirdseyeView || u.id == "self" || u.id == kBirdseyeUserId) {
      throw std::invalid_argument("user id \"" + u.id + "\" is reserved or empty");
    }
    if (!ids.insert(u.id).second) throw std::invalid_argument("duplicate user id \"" + u.id + "\"");
    if (u.token.empty() || !tokens.insert(u.token).second) {
      throw std::invalid_argument("user \"" + u.id + "\": empty or duplicate token");
    }
    if (u.role != "radiologist" && u.role != "surgeon" && u.role != "observer") {
      throw std::invalid_argument("user \"" + u.id + "\": unknown role \"" + u.role + "\"");
    }
  }
  const User templ = scene.users.front();
  std::vector<User> lensUsers;
  for (const auto& su : users_) {
    if (su.role == "observer") continue;
    const User* existing = scene.findUser(su.id);
    User u = existing ? *existing : templ;
    u.id = su.id;
    u.role = su.role;
    lensUsers.push_back(std::move(u));
    authority_[su.id] = {};
  }
  // A scene user may show other users' lenses; only lens users remain to be shown.
  for (User& u : lensUsers) {
    std::erase_if(u.showsLensesOf, [&](const std::string& id) {
      return std::none_of(lensUsers.begin(), lensUsers.end(), [&](const User& o) { return o.id == id; });
    });
  }
  scene.users = std::move(lensUsers);
  scene_ = std::move(scene);
  birdseyeCamera_ = templ.camera;
  birdseyeViewport_ = templ.viewport;
  birdseyeRegions_ = templ.regions;
}

// ---- lookups ------------------------------------------------------------------------------

const SessionUser* Session::userByToken(const std::string& token) const {
  for (const auto& u : users_) {
    if (u.token == token) return &u;
  }
  return nullptr;
}

const SessionUser* Session::user(const std::string& id) const {
  for (const auto& u : users_) {
    if (u.id == id) return &u;
  }
  return nullptr;
}

User* Session::lensUser(const std::string& id) { return scene_.findUser(id); }
const User* Session::lensUser(const std::string& id) const { return scene_.findUser(id); }

std::vector<ViewId> Session::viewIds() const { return allViews(); }

std::vector<ViewId> Session::allViews() const {
  std::vector<ViewId> v{kBirdseyeViewId};
  for (std::size_t i = 0; i < scene_.users.size(); ++i) v.push_back(static_cast<ViewId>(i + 1));
  return v;
}

std::optional<ViewId> Session::viewOfUser(const std::string& userId) const {
  for (std::size_t i = 0; i < scene_.users.size(); ++i) {
    if (scene_.users[i].id == userId) return static_cast<ViewId>(i + 1);
  }
  return std::nullopt;
}

std::string Session::viewName(ViewId v) const {
  if (v == kBirdseyeViewId) return protocol::kBirdseyeView;
  if (v <= scene_.users.size()) return scene_.users[v - 1].id;
  return "";
}

std::optional<std::string> Session::controllerOf(const std::string& userId) const {
  auto it = authority_.find(userId);
  return it == authority_.end() ? std::nullopt : it->second.controller;
}

bool Session::depthOnly(const std::string& userId) const {
  auto it = authority_.find(userId);
  return it != authority_.end() && it->second.depthOnly;
}

void Session::setConnected(const std::string& userId, bool connected) {
  int& n = connections_[userId];
  n = std::max(0, n + (connected ? 1 : -1));
}

// ---- authority ----------------------------------------------------------------------------

Session::Authorisation Session::authorize(const SessionUser& actor, Action action,
                                          const std::optional<std::string>& targetUserId) const {
  Authorisation out;
  std::string key = kTargetSession;
  if (targetUserId) {
    const SessionUser* target = user(*targetUserId);
    if (target == nullptr) {
      out.error = ProtocolError{ErrorCode::UnknownTarget, "/target",
                                "no user \"" + *targetUserId + "\"", ""};
      return out;
    }
    key = target->id == actor.id ? std::string(kTargetSelf) : target->role;
  }
  const Rule rule = table_.lookup(actor.role, action, key);
  out.rule = rule.name();
  if (rule.effect == Effect::Deny) {
    out.error = ProtocolError{ErrorCode::Denied, "", out.rule + ": " + rule.why, out.rule};
    return out;
  }
  if (rule.effect == Effect::Constrained) {
    out.constraints = rule.constraints;
    if ((rule.constraints & kRequiresControl) != 0 && targetUserId &&
        controllerOf(*targetUserId) != actor.id) {
      out.error = ProtocolError{ErrorCode::NotInControl, "/target",
                                out.rule + ": " + rule.why + " (take_control first)", out.rule};
    }
  }
  return out;
}

ApplyResult Session::refuse(ErrorCode code, std::string field, std::string message,
                            std::string rule) const {
  ApplyResult r;
  r.error = ProtocolError{code, std::move(field), std::move(message), std::move(rule)};
  return r;
}

std::optional<std::string> Session::resolveLensTarget(const SessionUser& actor,
                                                      const protocol::Target& t,
                                                      ApplyResult* err) const {
  const std::string id = t.value_or(actor.id);
  if (lensUser(id) == nullptr) {
    *err = refuse(ErrorCode::UnknownTarget, t ? "/target" : "",
                  user(id) ? "user \"" + id + "\" has no lens (observers only watch)"
                           : "no user \"" + id + "\"");
    return std::nullopt;
  }
  return id;
}

std::optional<ViewId> Session::resolveView(const SessionUser& actor, const std::string& name) const {
  if (name == protocol::kBirdseyeView) return kBirdseyeViewId;
  return viewOfUser(name == "self" ? actor.id : name);
}

std::optional<Session::LensAct> Session::actOnLens(const SessionUser& actor, const protocol::Target& t,
                                                   Action action, ApplyResult* refused) {
  const auto id = resolveLensTarget(actor, t, refused);
  if (!id) return std::nullopt;
  const auto auth = authorize(actor, action, *id);
  if (auth.error) {
    *refused = refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
    return std::nullopt;
  }
  return LensAct{*id, lensUser(*id), auth.constraints, auth.rule};
}

std::optional<ViewId> Session::actOnView(const SessionUser& actor, const std::string& name, Action action,
                                         const std::string& field, ApplyResult* refused) const {
  const auto view = resolveView(actor, name);
  if (!view) {
    *refused = refuse(ErrorCode::UnknownView, field, field + ": no view \"" + name + "\"");
    return std::nullopt;
  }
  const std::optional<std::string> target =
      *view == kBirdseyeViewId ? std::nullopt : std::optional<std::string>(viewName(*view));
  const auto auth = authorize(actor, action, target);
  if (auth.error) {
    *refused = refuse(auth.error->code, field, auth.error->message, auth.rule);
    return std::nullopt;
  }
  return view;
}

ApplyResult Session::lensChanged(const std::string& id) const {
  ApplyResult r;
  dirtyLens(id, &r);
  r.stateChanged = true;
  return r;
}

// ---- apply --------------------------------------------------------------------------------

ApplyResult Session::apply(const std::string& actorId, const protocol::Body& input, TimeUs t) {
  const SessionUser* actor = user(actorId);
  if (actor == nullptr) return refuse(ErrorCode::Internal, "", "unknown actor \"" + actorId + "\"");
  if (t > scene_.nowUs) scene_.nowUs = t;
  return std::visit(
      [&](const auto& m) -> ApplyResult {
        using M = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<M, protocol::Hello>) {
          return refuse(ErrorCode::AlreadyAuthenticated, "", "hello is only the first message");
        } else if constexpr (std::is_same_v<M, protocol::LensPose>) {
          return applyPose(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::LensNudge>) {
          return applyNudge(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::SliceScroll>) {
          return applySlice(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::SetAssignment>) {
          return applyAssignment(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::SetPreset>) {
          return applyPresetMsg(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::TraceSettings>) {
          return applyTrace(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::Sculpt>) {
          return applySculpt(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::CameraSet>) {
          return applyCamera(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::ViewportSet>) {
          return applyViewport(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::Subscribe>) {
          return applySubscribe(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::TakeControl>) {
          return applyTake(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::ReleaseControl>) {
          return applyRelease(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::LockDof>) {
          return applyLock(*actor, m);
        } else {
          static_assert(std::is_same_v<M, protocol::CopyLens>);
          return applyCopy(*actor, m, t);
        }
      },
      input);
}

void Session::dirtyLens(const std::string& id, ApplyResult* r) const {
  // The owner's view, the bird's-eye view (it shows every lens) and any view that shows this lens.
  r->dirtyViews.push_back(*viewOfUser(id));
  r->dirtyViews.push_back(kBirdseyeViewId);
  for (const User& u : scene_.users) {
    if (std::find(u.showsLensesOf.begin(), u.showsLensesOf.end(), id) != u.showsLensesOf.end()) {
      r->dirtyViews.push_back(*viewOfUser(u.id));
    }
  }
}

void Session::moveLens(User& u, const Pose& p, TimeUs t) {
  u.lens.solid.pose = p;
  u.lensHistory.record(t, p);
  u.lensHistory.expire(t);
}

ApplyResult Session::applyPose(const SessionUser& a, const protocol::LensPose& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::MoveLens, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  User& u = *lens->user;
  const Pose current = u.lens.solid.pose;
  Pose requested{m.position, m.orientation};
  // A tracker cannot move along one axis only: its pose is projected onto the free degrees of
  // freedom (the locked part is dropped), where a nudge that touches a locked one is refused.
  if ((lens->constraints & kWithinLocks) != 0) {
    if (depthOnly(id)) {
      const glm::dvec3 axis = current.axis(2);
      requested.position = current.position + axis * glm::dot(m.position - current.position, axis);
      requested.orientation = current.orientation;
    } else if (u.lens.locks.any()) {
      requested = applyLocks(current, requested, u.lens.locks);
    }
  }
  moveLens(u, requested, t);
  return lensChanged(id);
}

ApplyResult Session::applyNudge(const SessionUser& a, const protocol::LensNudge& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::MoveLens, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  User& u = *lens->user;
  const Pose current = u.lens.solid.pose;
  const glm::dvec3 worldMove = current.orientation * m.translateMm;
  if ((lens->constraints & kWithinLocks) != 0) {
    const std::string lockRule = lens->rule + ": the lens of \"" + id + "\" is locked";
    if (depthOnly(id)) {
      if (std::fabs(m.translateMm.x) > kLockEpsilon || std::fabs(m.translateMm.y) > kLockEpsilon) {
        return refuse(ErrorCode::DofLocked, "/translate_mm",
                      lockRule + " to depth only (translate along local z)", lens->rule);
      }
      for (int i = 0; i < 3; ++i) {
        if (std::fabs(m.rotateRad[i]) > kLockEpsilon) {
          return refuse(ErrorCode::DofLocked, "/rotate_rad", lockRule + " to depth only (no rotation)",
                        lens->rule);
        }
      }
    } else {
      for (int i = 0; i < 3; ++i) {
        if (u.lens.locks.translation[static_cast<std::size_t>(i)] && std::fabs(worldMove[i]) > kLockEpsilon) {
          return refuse(ErrorCode::DofLocked, "/translate_mm",
                        lockRule + " in world " + "xyz"[i] + " translation", lens->rule);
        }
        if (u.lens.locks.rotation[static_cast<std::size_t>(i)] && std::fabs(m.rotateRad[i]) > kLockEpsilon) {
          return refuse(ErrorCode::DofLocked, "/rotate_rad",
                        lockRule + " in rotation about local " + "xyz"[i], lens->rule);
        }
      }
    }
  }
  Pose p = current;
  p.position += worldMove;
  glm::dquat q = current.orientation;
  for (int i = 0; i < 3; ++i) {
    if (m.rotateRad[i] == 0.0) continue;
    glm::dvec3 axis(0.0);
    axis[i] = 1.0;
    q = q * quaternionFromAxisAngle(axis, m.rotateRad[i]);  // local axes: right-multiply
  }
  p.orientation = glm::normalize(q);
  moveLens(u, p, t);
  return lensChanged(id);
}

ApplyResult Session::applySlice(const SessionUser& a, const protocol::SliceScroll& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  User& u = *lens->user;
  const double cur = u.sliceHistory.current(t).value_or(u.regions[Region::Focus].sliceDepth);
  const double depth = m.depth ? *m.depth : std::clamp(cur + *m.delta, 0.0, 1.0);
  u.sliceHistory.record(t, depth);
  u.sliceHistory.expire(t);
  u.regions[Region::Focus].sliceDepth = depth;
  return lensChanged(id);
}

ApplyResult Session::applyAssignment(const SessionUser& a, const protocol::SetAssignment& m) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  Region region = Region::Focus;
  parseRegion(m.region, &region);
  User& u = *lens->user;
  Assignment as = u.regions[region];
  if (m.mode) parseMode(*m.mode, &as.mode);
  if (m.dataset) {
    if (scene_.findDataset(*m.dataset) == nullptr) {
      return refuse(ErrorCode::UnknownName, "/dataset", "/dataset: no dataset \"" + *m.dataset + "\"");
    }
    as.dataset = *m.dataset;
  }
  if (m.transferFunction) {
    if (scene_.findTransferFunction(*m.transferFunction) == nullptr) {
      return refuse(ErrorCode::UnknownName, "/transfer_function",
                    "/transfer_function: no transfer function \"" + *m.transferFunction + "\"");
    }
    as.transferFunction = *m.transferFunction;
  }
  if (as.mode != Mode::Hidden &&
      (scene_.findDataset(as.dataset) == nullptr || scene_.findTransferFunction(as.transferFunction) == nullptr)) {
    return refuse(ErrorCode::UnknownName, "/mode",
                  "/mode: a visible region needs a dataset and a transfer function");
  }
  if (m.sliceDepth) as.sliceDepth = *m.sliceDepth;
  if (m.subvolume) {
    as.subvolumeFront = (*m.subvolume)[0];
    as.subvolumeBack = (*m.subvolume)[1];
  }
  if (m.subvolumeFromHistory) as.subvolumeFromHistory = *m.subvolumeFromHistory;
  if (m.chromadepth) as.chromadepth = *m.chromadepth;
  if (m.shading) as.shading = *m.shading;
  u.regions[region] = as;
  return lensChanged(id);
}

ApplyResult Session::applyPresetMsg(const SessionUser& a, const protocol::SetPreset& m) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  if (findPreset(m.name) == nullptr) {
    return refuse(ErrorCode::UnknownName, "/name", "/name: no preset \"" + m.name + "\"");
  }
  const User& u = *lens->user;
  const Assignment& ctx = u.regions[Region::Context];
  const Assignment& foc = u.regions[Region::Focus];
  const std::string firstDataset = scene_.datasets.empty() ? "" : scene_.datasets.front().id;
  const std::string firstTf = scene_.transferFunctions.empty() ? "" : scene_.transferFunctions.begin()->first;
  PresetInputs in;
  in.contextDataset = m.context.value_or(scene_.findDataset(ctx.dataset) ? ctx.dataset : firstDataset);
  in.contextTf = m.contextTf.value_or(scene_.findTransferFunction(ctx.transferFunction) ? ctx.transferFunction : firstTf);
  in.focusDataset = m.focus.value_or(scene_.findDataset(foc.dataset) ? foc.dataset : in.contextDataset);
  in.focusTf = m.focusTf.value_or(scene_.findTransferFunction(foc.transferFunction) ? foc.transferFunction : in.contextTf);
  const std::pair<const char*, const std::string*> names[] = {
      {"/context", &in.contextDataset}, {"/focus", &in.focusDataset}};
  for (const auto& [field, name] : names) {
    if (scene_.findDataset(*name) == nullptr) {
      return refuse(ErrorCode::UnknownName, field, std::string(field) + ": no dataset \"" + *name + "\"");
    }
  }
  const std::pair<const char*, const std::string*> tfs[] = {
      {"/context_tf", &in.contextTf}, {"/focus_tf", &in.focusTf}};
  for (const auto& [field, name] : tfs) {
    if (scene_.findTransferFunction(*name) == nullptr) {
      return refuse(ErrorCode::UnknownName, field,
                    std::string(field) + ": no transfer function \"" + *name + "\"");
    }
  }
  // A preset may also set the shared sculpt region: apply it to a copy, keep it only when whole.
  Scene next = scene_;
  try {
    applyPreset(next, id, m.name, in);
  } catch (const std::exception& e) {
    return refuse(ErrorCode::UnknownName, "/name", e.what());
  }
  const bool sculptChanged = next.sculpt.saved != scene_.sculpt.saved;
  scene_ = std::move(next);
  if (sculptChanged) {
    undo_.clear();
    redo_.clear();
    r.dirtyViews = allViews();
  } else {
    dirtyLens(id, &r);
  }
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyTrace(const SessionUser& a, const protocol::TraceSettings& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  User& u = *lens->user;
  if (m.spanS) u.lensHistory.spanUs = secondsToUs(*m.spanS);
  if (m.enabled) u.lensHistory.setEnabled(*m.enabled);
  if (m.paused) u.lensHistory.setPaused(*m.paused, t);
  if (m.wUser) u.regions.traceBlend.wUser = *m.wUser;
  if (m.distanceWeight) u.regions.traceBlend.distanceWeight = *m.distanceWeight;
  // The trace shows in the owner's view only (other views show a lens without its trace).
  r.dirtyViews.push_back(*viewOfUser(id));
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applySculpt(const SessionUser& a, const protocol::Sculpt& m) {
  const auto auth = authorize(a, Action::Sculpt, std::nullopt);
  if (auth.error) return refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
  auto& saved = scene_.sculpt.saved;
  using Act = protocol::Sculpt::Action;
  switch (m.action) {
    case Act::Save: {
      const User* u = lensUser(a.id);
      if (u == nullptr) return refuse(ErrorCode::UnknownTarget, "", "\"" + a.id + "\" has no lens to save");
      if (saved.size() >= kMaxSculptPoses) {
        return refuse(ErrorCode::Unavailable, "/action",
                      "the sculpt region holds the most poses a session keeps (" +
                          std::to_string(kMaxSculptPoses) + ")");
      }
      saved.push_back(u->lens.solid);
      undo_.push_back({SculptOp::Kind::Save, {u->lens.solid}});
      redo_.clear();
      break;
    }
    case Act::Clear:
      if (saved.empty()) return refuse(ErrorCode::Unavailable, "/action", "nothing to clear");
      undo_.push_back({SculptOp::Kind::Clear, saved});
      saved.clear();
      redo_.clear();
      break;
    case Act::Undo: {
      if (undo_.empty()) return refuse(ErrorCode::Unavailable, "/action", "nothing to undo");
      SculptOp op = std::move(undo_.back());
      undo_.pop_back();
      if (op.kind == SculptOp::Kind::Save) {
        saved.pop_back();
      } else {
        saved = op.solids;
      }
      redo_.push_back(std::move(op));
      break;
    }
    case Act::Redo: {
      if (redo_.empty()) return refuse(ErrorCode::Unavailable, "/action", "nothing to redo");
      SculptOp op = std::move(redo_.back());
      redo_.pop_back();
      if (op.kind == SculptOp::Kind::Save) {
        saved.push_back(op.solids.front());
      } else {
        saved.clear();
      }
      undo_.push_back(std::move(op));
      break;
    }
  }
  ApplyResult r;
  r.dirtyViews = allViews();
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyCamera(const SessionUser& a, const protocol::CameraSet& m) {
  ApplyResult refused;
  const auto view = actOnView(a, m.view, Action::SetView, "/view", &refused);
  if (!view) return refused;
  const std::optional<std::string> target =
      *view == kBirdseyeViewId ? std::nullopt : std::optional<std::string>(viewName(*view));
  Camera c = *view == kBirdseyeViewId ? birdseyeCamera_ : lensUser(*target)->camera;
  if (m.projection) c.projection = *m.projection == "perspective" ? Projection::Perspective : Projection::Orthographic;
  if (m.eye) c.eye = *m.eye;
  if (m.target) c.target = *m.target;
  if (m.up) c.up = *m.up;
  if (m.fovYDeg) c.fovYDegrees = *m.fovYDeg;
  if (m.orthoHeightMm) c.orthoHeightMm = *m.orthoHeightMm;
  const glm::dvec3 fwd = c.target - c.eye;
  if (glm::length(fwd) < 1e-6) return refuse(ErrorCode::BadField, "/eye", "/eye: eye and target coincide");
  // The up vector must not be parallel to the view direction (the view would have no roll).
  if (glm::length(glm::cross(glm::normalize(fwd), glm::normalize(c.up))) < 1e-6) {
    return refuse(ErrorCode::BadField, "/up", "/up: up is parallel to the view direction");
  }
  if (*view == kBirdseyeViewId) {
    birdseyeCamera_ = c;
  } else {
    lensUser(*target)->camera = c;
  }
  ApplyResult r;
  r.dirtyViews.push_back(*view);
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyViewport(const SessionUser& a, const protocol::ViewportSet& m) {
  ApplyResult refused;
  const auto view = actOnView(a, m.view, Action::SetView, "/view", &refused);
  if (!view) return refused;
  const std::optional<std::string> target =
      *view == kBirdseyeViewId ? std::nullopt : std::optional<std::string>(viewName(*view));
  const Viewport vp{m.width, m.height};
  if (*view == kBirdseyeViewId) {
    birdseyeViewport_ = vp;
  } else {
    lensUser(*target)->viewport = vp;
  }
  ApplyResult r;
  r.dirtyViews.push_back(*view);
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applySubscribe(const SessionUser& a, const protocol::Subscribe& m) const {
  std::vector<ViewId> views;
  for (std::size_t i = 0; i < m.views.size(); ++i) {
    const std::string field = "/views/" + std::to_string(i);
    ApplyResult refused;
    const auto view = actOnView(a, m.views[i], Action::WatchView, field, &refused);
    if (!view) return refused;
    if (std::find(views.begin(), views.end(), *view) == views.end()) views.push_back(*view);
  }
  ApplyResult r;
  r.subscription = std::move(views);
  return r;
}

ApplyResult Session::applyTake(const SessionUser& a, const protocol::TakeControl& m) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::TakeControl, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  auto& la = authority_[id];
  if (la.controller && *la.controller != a.id) {
    return refuse(ErrorCode::Unavailable, "/target",
                  "the lens of \"" + id + "\" is controlled by \"" + *la.controller + "\"", lens->rule);
  }
  la.controller = a.id;
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyRelease(const SessionUser& a, const protocol::ReleaseControl& m) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::ReleaseControl, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  // Releasing hands the lens back whole: the locks the controller set go with it (the owner may
  // not be allowed to lift them itself).
  auto& la = authority_[id];
  la.controller.reset();
  la.depthOnly = false;
  lensUser(id)->lens.locks = DofLocks{};
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyLock(const SessionUser& a, const protocol::LockDof& m) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::LockDof, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  User& u = *lens->user;
  auto& la = authority_[id];
  la.depthOnly = m.depthOnly;
  if (m.depthOnly) {
    // The lens's own locks record rotation; translation across the axis is the depth-only rule.
    u.lens.locks.translation = {false, false, false};
    u.lens.locks.rotation = {true, true, true};
  } else {
    u.lens.locks.translation = m.translation;
    u.lens.locks.rotation = m.rotation;
  }
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyCopy(const SessionUser& a, const protocol::CopyLens& m, TimeUs t) {
  ApplyResult r;
  const User* mine = lensUser(a.id);
  if (mine == nullptr) return refuse(ErrorCode::UnknownTarget, "", "\"" + a.id + "\" has no lens to copy");
  const auto id = resolveLensTarget(a, m.target, &r);
  if (!id) return r;
  const auto auth = authorize(a, Action::CopyLens, *id);
  if (auth.error) return refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
  User& u = *lensUser(*id);
  const Solid src = mine->lens.solid;
  u.lens.solid.shape = src.shape;
  u.lens.solid.size = src.size;
  moveLens(u, src.pose, t);
  dirtyLens(*id, &r);
  r.stateChanged = true;
  return r;
}

// ---- frames -------------------------------------------------------------------------------

FrameSnapshot Session::snapshot(ViewId view, TimeUs t) const {
  auto scene = std::make_shared<Scene>(scene_);
  scene->nowUs = t;
  FrameSnapshot s;
  s.timeUs = t;
  if (view == kBirdseyeViewId) {
    // The shared view: the context and the sculpt region of the session, and every lens user's
    // lens with its owner's focus assignment inside (in the order of the session's users); the
    // clients draw each lens's outline, owner and control state from the state message.
    User b;
    b.id = kBirdseyeUserId;
    b.role = "observer";
    b.camera = birdseyeCamera_;
    b.viewport = birdseyeViewport_;
    b.regions = birdseyeRegions_;
    b.lens.enabled = false;
    b.lensHistory.enabled = false;
    b.lensHistory.entries.clear();
    b.sliceHistory.entries.clear();
    for (const User& u : scene_.users) b.showsLensesOf.push_back(u.id);
    scene->users.push_back(std::move(b));
    s.userId = kBirdseyeUserId;
    s.viewport = birdseyeViewport_;
  } else {
    if (view == 0 || view > scene_.users.size()) throw std::invalid_argument("no view " + std::to_string(view));
    const User& u = scene_.users[view - 1];
    s.userId = u.id;
    s.viewport = u.viewport;
  }
  s.scene = std::move(scene);
  return s;
}

bool Session::animating(ViewId view, TimeUs t) const {
  if (view == kBirdseyeViewId) {
    if (usesAnimatedDataset(scene_, birdseyeRegions_)) return true;
    return std::any_of(scene_.users.begin(), scene_.users.end(),
                       [&](const User& u) { return lensAnimates(scene_, u, t); });
  }
  if (view == 0 || view > scene_.users.size()) return false;
  const User& u = scene_.users[view - 1];
  if (usesAnimatedDataset(scene_, u.regions)) return true;
  for (const std::string& id : u.showsLensesOf) {
    if (lensAnimates(scene_, *lensUser(id), t)) return true;
  }
  // The trace fades while it has poses and is not frozen.
  if (u.lensHistory.enabled && !u.lensHistory.paused && !u.lensHistory.tracePoses(t).empty()) {
    return true;
  }
  // The sub-volume shrinks until its oldest and newest entries meet.
  const auto sub = u.sliceHistory.subvolume(t);
  return sub && sub->first != sub->second;
}

// ---- state messages -----------------------------------------------------------------------

nlohmann::json Session::stateJson(TimeUs t) const {
  nlohmann::json users = nlohmann::json::array();
  for (const auto& su : users_) {
    auto c = connections_.find(su.id);
    nlohmann::json j = {{"id", su.id},
                        {"name", su.name},
                        {"role", su.role},
                        {"connected", c != connections_.end() && c->second > 0}};
    const User* u = lensUser(su.id);
    if (u == nullptr) {
      j["view"] = nullptr;
      users.push_back(std::move(j));
      continue;
    }
    j["view"] = *viewOfUser(su.id);
    nlohmann::json lens = solidJson(u->lens.solid);
    lens["enabled"] = u->lens.enabled;
    j["lens"] = std::move(lens);
    const auto ctl = controllerOf(su.id);
    j["controller"] = ctl ? nlohmann::json(*ctl) : nlohmann::json(nullptr);
    j["locks"] = {{"translation", bool3(u->lens.locks.translation)},
                  {"rotation", bool3(u->lens.locks.rotation)},
                  {"depth_only", depthOnly(su.id)}};
    const RegionSet resolved = resolvedRegionsAt(*u, t);
    nlohmann::json regions = nlohmann::json::object();
    for (Region r : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
      const Assignment& a = resolved[r];
      regions[regionName(r)] = {{"mode", modeName(a.mode)},
                                {"dataset", a.dataset},
                                {"transfer_function", a.transferFunction},
                                {"slice_depth", a.sliceDepth},
                                {"subvolume", {a.subvolumeFront, a.subvolumeBack}},
                                {"chromadepth", a.chromadepth},
                                {"shading", a.shading}};
    }
    j["regions"] = std::move(regions);
    j["trace"] = {{"span_s", static_cast<double>(u->lensHistory.spanUs) / 1e6},
                  {"paused", u->lensHistory.paused},
                  {"enabled", u->lensHistory.enabled},
                  {"w_user", u->regions.traceBlend.wUser},
                  {"distance_weight", u->regions.traceBlend.distanceWeight},
                  {"poses", u->lensHistory.tracePoses(t).size()}};
    j["camera"] = cameraJson(u->camera);
    j["viewport"] = {{"width", u->viewport.width}, {"height", u->viewport.height}};
    users.push_back(std::move(j));
  }
  return {{"type", "state"},
          {"session_time_us", t},
          {"users", std::move(users)},
          {"birdseye",
           {{"view", kBirdseyeViewId},
            {"camera", cameraJson(birdseyeCamera_)},
            {"viewport", {{"width", birdseyeViewport_.width}, {"height", birdseyeViewport_.height}}}}},
          {"sculpt", {{"count", scene_.sculpt.saved.size()}, {"undo", undo_.size()}, {"redo", redo_.size()}}}};
}

nlohmann::json Session::welcomeJson(const std::string& userId, TimeUs t) const {
  const SessionUser* u = user(userId);
  nlohmann::json views = nlohmann::json::array();
  for (ViewId v : allViews()) views.push_back({{"id", v}, {"name", viewName(v)}});
  nlohmann::json datasets = nlohmann::json::array();
  for (const auto& d : scene_.datasets) {
    datasets.push_back({{"id", d.id}, {"frames", d.frames.size()}});
  }
  nlohmann::json tfs = nlohmann::json::array();
  for (const auto& [id, tf] : scene_.transferFunctions) tfs.push_back(id);
  nlohmann::json presets = nlohmann::json::array();
  for (const auto& p : presetList()) presets.push_back(p.name);
  nlohmann::json rules = nlohmann::json::array();
  for (const auto& r : table_.rules()) {
    rules.push_back({{"rule", r.name()}, {"effect", effectName(r.effect)}, {"why", r.why}});
  }
  const auto own = u ? viewOfUser(u->id) : std::nullopt;
  return {{"type", "welcome"},
          {"protocol", protocol::kProtocolVersion},
          {"server", std::string(protocol::projectVersion())},
          {"you",
           {{"id", u ? u->id : ""},
            {"name", u ? u->name : ""},
            {"role", u ? u->role : ""},
            {"view", own ? nlohmann::json(*own) : nlohmann::json(nullptr)}}},
          {"views", std::move(views)},
          {"datasets", std::move(datasets)},
          {"transfer_functions", std::move(tfs)},
          {"presets", std::move(presets)},
          {"authority", std::move(rules)},
          {"state", stateJson(t)}};
}

}  // namespace lensroom::server
