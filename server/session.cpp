// The session's core: construction, lookups, authority, and applying an input through the gate
// (the lens and view inputs are in session_lenses.cpp and session_views.cpp, the state messages
// in session_state.cpp, checkpoints in session_checkpoint.cpp).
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
        } else if constexpr (std::is_same_v<M, protocol::StoreView>) {
          return applyStoreView(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::TakeControl>) {
          return applyTake(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::ReleaseControl>) {
          return applyRelease(*actor, m);
        } else if constexpr (std::is_same_v<M, protocol::LockDof>) {
          return applyLock(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::LensShape>) {
          return applyShape(*actor, m, t);
        } else if constexpr (std::is_same_v<M, protocol::SliceHistorySettings>) {
          return applySliceHistory(*actor, m, t);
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

}  // namespace lensroom::server
