#include "server/session.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "protocol/json_reader.h"
#include "protocol/version.h"
#include "renderer/core/presets.h"
#include "server/token.h"

namespace lensroom::server {

using protocol::ErrorCode;
using protocol::ProtocolError;

namespace {

// A nudge component on a locked degree of freedom up to this is rounding (a local axis rotated
// into world coordinates leaves about 1e-16) and is set to zero; above it the nudge is refused.
// A micron (or a microradian) is far below any tracker's or mouse's resolution.
constexpr double kLockEpsilon = 1e-6;

nlohmann::json solidJson(const Solid& s) {
  return {{"shape", solidShapeName(s.shape)},
          {"position", jsonVec3(s.pose.position)},
          {"orientation", jsonQuaternion(s.pose.orientation)},
          {"size", jsonVec3(s.size)}};
}

nlohmann::json cameraJson(const Camera& c) {
  return {{"projection", c.projection == Projection::Perspective ? "perspective" : "orthographic"},
          {"eye", jsonVec3(c.eye)},
          {"target", jsonVec3(c.target)},
          {"up", jsonVec3(c.up)},
          {"fov_y_deg", c.fovYDegrees},
          {"ortho_height_mm", c.orthoHeightMm}};
}

// The same refusal, reported at `field` (the member that named the view).
ApplyResult refuseAt(ApplyResult r, const std::string& field) {
  if (r.error && r.error->code != ErrorCode::Internal) r.error->field = field;
  return r;
}

nlohmann::json bool3(const std::array<bool, 3>& b) {
  return {b[0], b[1], b[2]};
}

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

Session::Session(Scene scene, std::vector<SessionUser> users, AuthorityTable table,
                 SessionLimits limits)
    : users_(std::move(users)), table_(std::move(table)), limits_(limits) {
  if (scene.users.empty()) throw std::invalid_argument("the scene has no user to copy");
  std::set<std::string> ids, tokens;
  for (auto& u : users_) {
    if (!protocol::isValidUserId(u.id)) {
      throw std::invalid_argument("user id " + protocol::quoteClient(u.id) + ": " +
                                  protocol::kUserIdRule);
    }
    if (u.id == protocol::kBirdseyeView || u.id == "self" || u.id == kBirdseyeUserId) {
      throw std::invalid_argument("user id \"" + u.id + "\" is reserved");
    }
    if (!ids.insert(u.id).second) throw std::invalid_argument("duplicate user id \"" + u.id + "\"");
    if (u.tokenSha256.empty()) {
      if (u.token.empty()) throw std::invalid_argument("user \"" + u.id + "\": no token");
      u.tokenSha256 = tokenDigest(u.token);
    }
    u.token.clear();  // only the digest stays in memory
    if (!tokens.insert(u.tokenSha256).second) {
      throw std::invalid_argument("user \"" + u.id + "\": duplicate token");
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
    u.lensHistory.maxEntries = limits_.maxTracePoses;
    lensUsers.push_back(std::move(u));
    authority_[su.id] = {};
  }
  // A scene user may show other users' lenses; only lens users remain to be shown.
  for (User& u : lensUsers) {
    std::erase_if(u.showsLensesOf, [&](const std::string& id) {
      return std::none_of(lensUsers.begin(), lensUsers.end(),
                          [&](const User& o) { return o.id == id; });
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
  const std::string digest = tokenDigest(token);
  const SessionUser* found = nullptr;
  for (const auto& u : users_) {
    if (sameDigest(u.tokenSha256, digest)) found = &u;
  }
  return found;
}

const SessionUser* Session::user(const std::string& id) const {
  for (const auto& u : users_) {
    if (u.id == id) return &u;
  }
  return nullptr;
}

User* Session::lensUser(const std::string& id) {
  return scene_.findUser(id);
}
const User* Session::lensUser(const std::string& id) const {
  return scene_.findUser(id);
}

std::vector<ViewId> Session::viewIds() const {
  return allViews();
}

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

void Session::resetPresence(TimeUs t) {
  connected_.clear();
  absentSince_.clear();
  startUs_ = t;
}

void Session::setConnected(const std::string& userId, bool connected, TimeUs t) {
  connected_[userId] = connected;
  if (connected) {
    absentSince_.erase(userId);
  } else {
    absentSince_.emplace(userId, t);  // keeps the earlier time when already absent
  }
}

bool Session::connected(const std::string& userId) const {
  auto it = connected_.find(userId);
  return it != connected_.end() && it->second;
}

std::vector<std::pair<std::string, std::string>> Session::expiredControls(TimeUs t) const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [id, la] : authority_) {
    if (!la.controller || connected(*la.controller)) continue;
    const auto since = absentSince_.find(*la.controller);
    // A holder never seen since this session (re)started counts as absent from its start.
    const TimeUs from = since != absentSince_.end() ? since->second : startUs_;
    if (t - from >= limits_.controlGraceUs) out.emplace_back(id, *la.controller);
  }
  return out;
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
                                "no user " + protocol::quoteClient(*targetUserId), ""};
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
                           : "no user " + protocol::quoteClient(id));
    return std::nullopt;
  }
  return id;
}

std::optional<ViewId> Session::resolveView(const SessionUser& actor,
                                           const std::string& name) const {
  if (name == protocol::kBirdseyeView) return kBirdseyeViewId;
  return viewOfUser(name == "self" ? actor.id : name);
}

std::optional<Session::LensAct> Session::actOnLens(const SessionUser& actor,
                                                   const protocol::Target& t, Action action,
                                                   ApplyResult* refused) {
  const auto id = resolveLensTarget(actor, t, refused);
  if (!id) return std::nullopt;
  const auto auth = authorize(actor, action, *id);
  if (auth.error) {
    *refused = refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
    return std::nullopt;
  }
  return LensAct{*id, lensUser(*id), auth.constraints, auth.rule};
}

std::optional<ViewId> Session::actOnView(const SessionUser& actor, const std::string& name,
                                         Action action, const std::string& field,
                                         ApplyResult* refused) const {
  const auto view = resolveView(actor, name);
  if (!view) {
    *refused =
        refuse(ErrorCode::UnknownView, field, field + ": no view " + protocol::quoteClient(name));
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
          return applyAssignment(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::SetPreset>) {
          return applyPresetMsg(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::TraceSettings>) {
          return applyTrace(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::Sculpt>) {
          return applySculpt(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::CameraSet>) {
          return applyCamera(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::ViewportSet>) {
          return applyViewport(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::Subscribe>) {
          return applySubscribe(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::TakeControl>) {
          return applyTake(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::ReleaseControl>) {
          return applyRelease(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::LockDof>) {
          return applyLock(*actor, m, t);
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

// ---- the gate -----------------------------------------------------------------------------

User& Session::Proposal::lens(const Session& s, const std::string& id) {
  auto it = lenses.find(id);
  if (it == lenses.end()) it = lenses.emplace(id, *s.lensUser(id)).first;
  return it->second;
}

Pose Session::constrainToLocks(const std::string& id, const User& current,
                               const Pose& requested) const {
  const auto la = authority_.find(id);
  if (la != authority_.end() && la->second.depthOnly) {
    // Only translation along the lens axis is free: project onto the axis through the anchor,
    // computed from the anchor every time, so that nothing accumulates off the axis.
    const Pose anchor = la->second.depthAnchor.value_or(current.lens.solid.pose);
    const glm::dvec3 axis = anchor.axis(2);
    return {anchor.position + axis * glm::dot(requested.position - anchor.position, axis),
            anchor.orientation};
  }
  if (current.lens.locks.any())
    return applyLocks(current.lens.solid.pose, requested, current.lens.locks);
  return requested;
}

std::optional<ApplyResult> Session::gate(const SessionUser& actor, Proposal& p) const {
  auto check = [&](Action action,
                   const std::optional<std::string>& target) -> std::optional<ApplyResult> {
    const auto auth = authorize(actor, action, target);
    if (auth.error)
      return refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
    return std::nullopt;
  };
  for (auto& [id, next] : p.lenses) {
    const User& cur = *lensUser(id);
    if (next.id != cur.id || next.role != cur.role) {
      return refuse(ErrorCode::Internal, "",
                    "an input tried to change the identity of \"" + id + "\"");
    }
    Solid& solid = next.lens.solid;
    if (solid != cur.lens.solid) {
      const auto auth = authorize(actor, Action::MoveLens, id);
      if (auth.error)
        return refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
      if ((auth.constraints & kWithinLocks) != 0 && (depthOnly(id) || cur.lens.locks.any())) {
        // A locked lens keeps its shape and size; its pose keeps every locked degree of freedom.
        solid.shape = cur.lens.solid.shape;
        solid.size = cur.lens.solid.size;
        solid.pose = constrainToLocks(id, cur, solid.pose);
      }
    }
    if (next.lens.locks != cur.lens.locks || p.depthOnly.count(id) != 0) {
      if (auto r = check(Action::LockDof, id)) return r;
    }
    // The lens history changes with a move only in commit(), after the gate: a proposal that
    // changes it here changes the trace.
    if (next.regions != cur.regions || next.sliceHistory != cur.sliceHistory ||
        next.lensHistory != cur.lensHistory || next.lens.enabled != cur.lens.enabled ||
        next.showsLensesOf != cur.showsLensesOf) {
      if (auto r = check(Action::SetRegions, id)) return r;
    }
    if (next.camera != cur.camera || next.viewport != cur.viewport) {
      if (auto r = check(Action::SetView, id)) return r;
    }
  }
  if (p.sculpt) {
    if (auto r = check(Action::Sculpt, std::nullopt)) return r;
  }
  if (p.birdseye) {
    if (auto r = check(Action::SetBirdseye, std::nullopt)) return r;
  }
  return std::nullopt;
}

ApplyResult Session::commit(Proposal p, TimeUs t) {
  ApplyResult r;
  for (auto& [id, next] : p.lenses) {
    User& u = *lensUser(id);
    const bool moved = next.lens.solid.pose != u.lens.solid.pose;
    RegionSet shownRegions = next.regions;
    shownRegions.traceBlend = u.regions.traceBlend;  // the trace shows in the owner's view only
    const bool shown = moved || next.lens != u.lens || shownRegions != u.regions ||
                       next.sliceHistory != u.sliceHistory || next.showsLensesOf != u.showsLensesOf;
    u = std::move(next);
    if (moved) {
      u.lensHistory.maxEntries = limits_.maxTracePoses;
      u.lensHistory.record(t, u.lens.solid.pose);
      u.lensHistory.expire(t);
    }
    // A change of what the lens shows reaches every view that shows it; the trace and the camera
    // show in the owner's view only. The owner's view renders even for an input that changed
    // nothing, so that a frame carries its seq (frame headers' last_input_seq).
    if (shown) {
      dirtyLens(id, &r);
    } else {
      r.dirtyViews.push_back(*viewOfUser(id));
    }
  }
  for (const auto& [id, on] : p.depthOnly) {
    auto& la = authority_[id];
    la.depthOnly = on;
    la.depthAnchor = on ? std::optional<Pose>(lensUser(id)->lens.solid.pose) : std::nullopt;
  }
  if (p.sculpt) r.dirtyViews = allViews();
  if (p.birdseye) r.dirtyViews.push_back(kBirdseyeViewId);
  r.stateChanged = true;
  return r;
}

void Session::trimUndo() {
  // A Clear step holds every solid it cleared: bound the steps and the solids they hold.
  std::size_t solids = 0;
  for (const auto& op : undo_) solids += op.solids.size();
  std::size_t drop = 0;
  while (drop < undo_.size() &&
         (undo_.size() - drop > limits_.maxSculptUndo || solids > 2 * kMaxSculptPoses)) {
    solids -= undo_[drop].solids.size();
    ++drop;
  }
  undo_.erase(undo_.begin(), undo_.begin() + static_cast<std::ptrdiff_t>(drop));
}

// ---- inputs -------------------------------------------------------------------------------

ApplyResult Session::applyPose(const SessionUser& a, const protocol::LensPose& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::MoveLens, &r);
  if (!lens) return r;
  // A tracker cannot move along one axis only: the gate projects its pose onto the free degrees
  // of freedom, where a nudge that touches a locked one is refused.
  Proposal p;
  p.lens(*this, lens->id).lens.solid.pose = Pose{m.position, m.orientation};
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applyNudge(const SessionUser& a, const protocol::LensNudge& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::MoveLens, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  const User& u = *lens->user;
  const Pose current = u.lens.solid.pose;
  glm::dvec3 translate = m.translateMm;
  glm::dvec3 rotate = m.rotateRad;
  glm::dvec3 worldMove = current.orientation * translate;
  if ((lens->constraints & kWithinLocks) != 0) {
    // A nudge that clearly moves a locked degree of freedom is refused; what is left below the
    // tolerance (rounding of a rotated axis) is set to zero, never applied.
    const std::string lockRule = lens->rule + ": the lens of \"" + id + "\" is locked";
    if (depthOnly(id)) {
      if (std::fabs(translate.x) > kLockEpsilon || std::fabs(translate.y) > kLockEpsilon) {
        return refuse(ErrorCode::DofLocked, "/translate_mm",
                      lockRule + " to depth only (translate along local z)", lens->rule);
      }
      for (int i = 0; i < 3; ++i) {
        if (std::fabs(rotate[i]) > kLockEpsilon) {
          return refuse(ErrorCode::DofLocked, "/rotate_rad",
                        lockRule + " to depth only (no rotation)", lens->rule);
        }
      }
      translate.x = translate.y = 0.0;
      rotate = glm::dvec3(0.0);
      worldMove = current.orientation * translate;
    } else {
      for (int i = 0; i < 3; ++i) {
        const auto k = static_cast<std::size_t>(i);
        if (u.lens.locks.translation[k]) {
          if (std::fabs(worldMove[i]) > kLockEpsilon) {
            return refuse(ErrorCode::DofLocked, "/translate_mm",
                          lockRule + " in world " + "xyz"[i] + " translation", lens->rule);
          }
          worldMove[i] = 0.0;
        }
        if (u.lens.locks.rotation[k]) {
          if (std::fabs(rotate[i]) > kLockEpsilon) {
            return refuse(ErrorCode::DofLocked, "/rotate_rad",
                          lockRule + " in rotation about local " + "xyz"[i], lens -> rule);
          }
          rotate[i] = 0.0;
        }
      }
    }
  }
  Pose next = current;
  next.position += worldMove;
  glm::dquat q = current.orientation;
  bool turned = false;
  for (int i = 0; i < 3; ++i) {
    if (rotate[i] == 0.0) continue;
    glm::dvec3 axis(0.0);
    axis[i] = 1.0;
    q = q * quaternionFromAxisAngle(axis, rotate[i]);  // local axes: right-multiply
    turned = true;
  }
  if (turned) next.orientation = glm::normalize(q);
  Proposal p;
  p.lens(*this, id).lens.solid.pose = next;
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applySlice(const SessionUser& a, const protocol::SliceScroll& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  Proposal p;
  User& u = p.lens(*this, lens->id);
  const double cur = u.sliceHistory.current(t).value_or(u.regions[Region::Focus].sliceDepth);
  const double depth = m.depth ? *m.depth : std::clamp(cur + *m.delta, 0.0, 1.0);
  u.sliceHistory.record(t, depth);
  u.sliceHistory.expire(t);
  u.regions[Region::Focus].sliceDepth = depth;
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applyAssignment(const SessionUser& a, const protocol::SetAssignment& m,
                                     TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  Region region = Region::Focus;
  parseRegion(m.region, &region);
  Assignment as = lens->user->regions[region];
  if (m.mode) parseMode(*m.mode, &as.mode);
  if (m.dataset) {
    if (scene_.findDataset(*m.dataset) == nullptr) {
      return refuse(ErrorCode::UnknownName, "/dataset",
                    "/dataset: no dataset " + protocol::quoteClient(*m.dataset));
    }
    as.dataset = *m.dataset;
  }
  if (m.transferFunction) {
    if (scene_.findTransferFunction(*m.transferFunction) == nullptr) {
      return refuse(
          ErrorCode::UnknownName, "/transfer_function",
          "/transfer_function: no transfer function " + protocol::quoteClient(*m.transferFunction));
    }
    as.transferFunction = *m.transferFunction;
  }
  if (as.mode != Mode::Hidden && (scene_.findDataset(as.dataset) == nullptr ||
                                  scene_.findTransferFunction(as.transferFunction) == nullptr)) {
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
  Proposal p;
  p.lens(*this, lens->id).regions[region] = as;
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applyPresetMsg(const SessionUser& a, const protocol::SetPreset& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  if (findPreset(m.name) == nullptr) {
    return refuse(ErrorCode::UnknownName, "/name",
                  "/name: no preset " + protocol::quoteClient(m.name));
  }
  const User& u = *lens->user;
  const Assignment& ctx = u.regions[Region::Context];
  const Assignment& foc = u.regions[Region::Focus];
  const std::string firstDataset = scene_.datasets.empty() ? "" : scene_.datasets.front().id;
  const std::string firstTf =
      scene_.transferFunctions.empty() ? "" : scene_.transferFunctions.begin()->first;
  PresetInputs in;
  in.contextDataset =
      m.context.value_or(scene_.findDataset(ctx.dataset) ? ctx.dataset : firstDataset);
  in.contextTf = m.contextTf.value_or(
      scene_.findTransferFunction(ctx.transferFunction) ? ctx.transferFunction : firstTf);
  in.focusDataset =
      m.focus.value_or(scene_.findDataset(foc.dataset) ? foc.dataset : in.contextDataset);
  in.focusTf = m.focusTf.value_or(
      scene_.findTransferFunction(foc.transferFunction) ? foc.transferFunction : in.contextTf);
  const std::pair<const char*, const std::string*> names[] = {{"/context", &in.contextDataset},
                                                              {"/focus", &in.focusDataset}};
  for (const auto& [field, name] : names) {
    if (scene_.findDataset(*name) == nullptr) {
      return refuse(ErrorCode::UnknownName, field,
                    std::string(field) + ": no dataset " + protocol::quoteClient(*name));
    }
  }
  const std::pair<const char*, const std::string*> tfs[] = {{"/context_tf", &in.contextTf},
                                                            {"/focus_tf", &in.focusTf}};
  for (const auto& [field, name] : tfs) {
    if (scene_.findTransferFunction(*name) == nullptr) {
      return refuse(ErrorCode::UnknownName, field,
                    std::string(field) + ": no transfer function " + protocol::quoteClient(*name));
    }
  }
  // The preset runs on a copy; what it changed becomes a proposal like any other input's, so that
  // each of its effects (a moved lens, seeded sculpt poses) passes the gate.
  Scene next = scene_;
  try {
    applyPreset(next, id, m.name, in);
  } catch (const std::exception& e) {
    return refuse(ErrorCode::UnknownName, "/name", e.what());
  }
  Proposal p;
  p.lens(*this, id) = *next.findUser(id);
  p.sculpt = next.sculpt.saved != scene_.sculpt.saved;
  if (auto refused = gate(a, p)) return *refused;
  if (p.sculpt) {
    undo_.clear();
    redo_.clear();
    scene_.sculpt.saved = std::move(next.sculpt.saved);
  }
  return commit(std::move(p), t);
}

ApplyResult Session::applyTrace(const SessionUser& a, const protocol::TraceSettings& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  Proposal p;
  User& u = p.lens(*this, lens->id);
  if (m.spanS) u.lensHistory.spanUs = secondsToUs(*m.spanS);
  if (m.enabled) u.lensHistory.setEnabled(*m.enabled);
  if (m.paused) u.lensHistory.setPaused(*m.paused, t);
  if (m.wUser) u.regions.traceBlend.wUser = *m.wUser;
  if (m.distanceWeight) u.regions.traceBlend.distanceWeight = *m.distanceWeight;
  u.lensHistory.maxEntries = limits_.maxTracePoses;
  u.lensHistory.expire(t);
  while (u.lensHistory.entries.size() > limits_.maxTracePoses) u.lensHistory.entries.pop_front();
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applySculpt(const SessionUser& a, const protocol::Sculpt& m) {
  Proposal p;
  p.sculpt = true;
  if (auto refused = gate(a, p)) return *refused;
  auto& saved = scene_.sculpt.saved;
  using Act = protocol::Sculpt::Action;
  switch (m.action) {
    case Act::Save: {
      const User* u = lensUser(a.id);
      if (u == nullptr)
        return refuse(ErrorCode::UnknownTarget, "", "\"" + a.id + "\" has no lens to save");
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
  trimUndo();
  ApplyResult r;
  r.dirtyViews = allViews();
  r.stateChanged = true;
  return r;
}

std::optional<ApplyResult> Session::checkViewport(const Viewport& vp) const {
  if (static_cast<std::int64_t>(vp.width) * vp.height > limits_.maxViewportPixels) {
    return refuse(ErrorCode::BadField, "/width",
                  "/width: " + std::to_string(vp.width) + " x " + std::to_string(vp.height) +
                      " is over max_viewport_pixels " + std::to_string(limits_.maxViewportPixels));
  }
  return std::nullopt;
}

ApplyResult Session::applyCamera(const SessionUser& a, const protocol::CameraSet& m, TimeUs t) {
  ApplyResult refused;
  const auto view = resolveView(a, m.view);
  if (!view)
    return refuse(ErrorCode::UnknownView, "/view",
                  "/view: no view " + protocol::quoteClient(m.view));
  const bool birdseye = *view == kBirdseyeViewId;
  Proposal p;
  Camera c = birdseye ? birdseyeCamera_ : lensUser(viewName(*view))->camera;
  if (m.projection)
    c.projection =
        *m.projection == "perspective" ? Projection::Perspective : Projection::Orthographic;
  if (m.eye) c.eye = *m.eye;
  if (m.target) c.target = *m.target;
  if (m.up) c.up = *m.up;
  if (m.fovYDeg) c.fovYDegrees = *m.fovYDeg;
  if (m.orthoHeightMm) c.orthoHeightMm = *m.orthoHeightMm;
  if (birdseye) {
    p.birdseye = true;
  } else {
    p.lens(*this, viewName(*view)).camera = c;
  }
  if (auto r = gate(a, p)) return refuseAt(std::move(*r), "/view");
  const glm::dvec3 fwd = c.target - c.eye;
  if (glm::length(fwd) < 1e-6)
    return refuse(ErrorCode::BadField, "/eye", "/eye: eye and target coincide");
  // The up vector must not be parallel to the view direction (the view would have no roll).
  if (glm::length(glm::cross(glm::normalize(fwd), glm::normalize(c.up))) < 1e-6) {
    return refuse(ErrorCode::BadField, "/up", "/up: up is parallel to the view direction");
  }
  if (birdseye) birdseyeCamera_ = c;
  return commit(std::move(p), t);
}

ApplyResult Session::applyViewport(const SessionUser& a, const protocol::ViewportSet& m, TimeUs t) {
  const auto view = resolveView(a, m.view);
  if (!view)
    return refuse(ErrorCode::UnknownView, "/view",
                  "/view: no view " + protocol::quoteClient(m.view));
  const bool birdseye = *view == kBirdseyeViewId;
  const Viewport vp{m.width, m.height};
  Proposal p;
  if (birdseye) {
    p.birdseye = true;
  } else {
    p.lens(*this, viewName(*view)).viewport = vp;
  }
  if (auto r = gate(a, p)) return refuseAt(std::move(*r), "/view");
  if (auto r = checkViewport(vp)) return *r;
  if (birdseye) birdseyeViewport_ = vp;
  return commit(std::move(p), t);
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
                  "the lens of \"" + id + "\" is controlled by \"" + *la.controller + "\"",
                  lens->rule);
  }
  la.controller = a.id;
  r.stateChanged = true;
  return r;
}

ApplyResult Session::releaseControl(const std::string& id) {
  // Releasing hands the lens back whole: the locks the controller set go with it (the owner may
  // not be allowed to lift them itself).
  auto& la = authority_[id];
  la = LensAuthority{};
  lensUser(id)->lens.locks = DofLocks{};
  ApplyResult r;
  r.stateChanged = true;
  return r;
}

ApplyResult Session::applyRelease(const SessionUser& a, const protocol::ReleaseControl& m) {
  ApplyResult r;
  const auto id = resolveLensTarget(a, m.target, &r);
  if (!id) return r;
  // Whoever holds the control may always give it back (the server does so for a holder whose
  // connection is gone); releasing another's control is the table's to allow.
  if (controllerOf(*id) != a.id) {
    const auto lens = actOnLens(a, m.target, Action::ReleaseControl, &r);
    if (!lens) return r;
  }
  return releaseControl(*id);
}

ApplyResult Session::applyLock(const SessionUser& a, const protocol::LockDof& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::LockDof, &r);
  if (!lens) return r;
  const std::string& id = lens->id;
  Proposal p;
  User& u = p.lens(*this, id);
  p.depthOnly[id] = m.depthOnly;
  if (m.depthOnly) {
    // The lens's own locks record rotation; translation across the axis is the depth-only rule.
    u.lens.locks.translation = {false, false, false};
    u.lens.locks.rotation = {true, true, true};
  } else {
    u.lens.locks.translation = m.translation;
    u.lens.locks.rotation = m.rotation;
  }
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applyCopy(const SessionUser& a, const protocol::CopyLens& m, TimeUs t) {
  ApplyResult r;
  const User* mine = lensUser(a.id);
  if (mine == nullptr)
    return refuse(ErrorCode::UnknownTarget, "", "\"" + a.id + "\" has no lens to copy");
  const auto lens = actOnLens(a, m.target, Action::CopyLens, &r);
  if (!lens) return r;
  // The copy is a move (and a resize) of the target's lens: the gate holds it to the move rule
  // and the target's locks like any other move.
  Proposal p;
  p.lens(*this, lens->id).lens.solid = mine->lens.solid;
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

// ---- frames -------------------------------------------------------------------------------

FrameSnapshot Session::snapshot(ViewId view, TimeUs t) const {
  auto scene = std::make_shared<Scene>(scene_);
  scene->nowUs = t;
  // A trace shows in its owner's view only: the frame keeps no other user's lens history.
  const std::string viewUser = view == kBirdseyeViewId ? std::string() : viewName(view);
  for (User& u : scene->users) {
    if (u.id != viewUser) u.lensHistory.entries.clear();
  }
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
    if (view == 0 || view > scene_.users.size())
      throw std::invalid_argument("no view " + std::to_string(view));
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
    nlohmann::json j = {
        {"id", su.id}, {"name", su.name}, {"role", su.role}, {"connected", connected(su.id)}};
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
                  {"poses", u->lensHistory.traceCount(t)}};
    j["camera"] = cameraJson(u->camera);
    j["viewport"] = {{"width", u->viewport.width}, {"height", u->viewport.height}};
    users.push_back(std::move(j));
  }
  return {
      {"type", "state"},
      {"session_time_us", t},
      {"users", std::move(users)},
      {"birdseye",
       {{"view", kBirdseyeViewId},
        {"camera", cameraJson(birdseyeCamera_)},
        {"viewport", {{"width", birdseyeViewport_.width}, {"height", birdseyeViewport_.height}}}}},
      {"sculpt",
       {{"count", scene_.sculpt.saved.size()}, {"undo", undo_.size()}, {"redo", redo_.size()}}}};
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
