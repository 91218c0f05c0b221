// The inputs that move or change a lens: pose, nudge, slice, assignment, preset, trace, sculpt,
// control, locks and copying a lens.
#include "server/session.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "protocol/json_reader.h"
#include "renderer/core/presets.h"

namespace lensroom::server {

using protocol::ErrorCode;
using protocol::ProtocolError;

namespace {

// A nudge component on a locked degree of freedom up to this is rounding (a local axis rotated
// into world coordinates leaves about 1e-16) and is set to zero; above it the nudge is refused.
// A micron (or a microradian) is far below any tracker's or mouse's resolution.
constexpr double kLockEpsilon = 1e-6;

}  // namespace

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
  if (m.distanceFalloffMm) u.regions.traceBlend.distanceFalloffMm = *m.distanceFalloffMm;
  u.lensHistory.maxEntries = limits_.maxTracePoses;
  u.lensHistory.expire(t);
  while (u.lensHistory.entries.size() > limits_.maxTracePoses) u.lensHistory.entries.pop_front();
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

ApplyResult Session::applySliceHistory(const SessionUser& a,
                                       const protocol::SliceHistorySettings& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::SetRegions, &r);
  if (!lens) return r;
  Proposal p;
  User& u = p.lens(*this, lens->id);
  u.sliceHistory.spanUs = secondsToUs(m.spanS);
  u.sliceHistory.expire(t);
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

ApplyResult Session::applyShape(const SessionUser& a, const protocol::LensShape& m, TimeUs t) {
  ApplyResult r;
  const auto lens = actOnLens(a, m.target, Action::MoveLens, &r);
  if (!lens) return r;
  SolidShape shape = SolidShape::Box;
  const bool newShape = m.shape && parseSolidShape(*m.shape, &shape);
  Proposal p;
  Solid& solid = p.lens(*this, lens->id).lens.solid;
  if (newShape) solid.shape = shape;
  if (m.sizeMm) solid.size = *m.sizeMm;
  if (auto refused = gate(a, p)) return *refused;
  // A lock the actor is held to keeps the shape and size (the gate put them back): say so rather
  // than acknowledge a change that did not happen.
  if ((newShape && solid.shape != shape) || (m.sizeMm && solid.size != *m.sizeMm)) {
    return refuse(
        ErrorCode::DofLocked, m.sizeMm ? "/size_mm" : "/shape",
        lens->rule + ": the lens of \"" + lens->id + "\" is locked: its shape and size are fixed",
        lens->rule);
  }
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
  // and the target's locks like any other move; the assignment, to the set_regions rule.
  Proposal p;
  User& target = p.lens(*this, lens->id);
  target.lens.solid = mine->lens.solid;
  if (m.assignment) target.regions[Region::Focus] = mine->regions[Region::Focus];
  if (auto refused = gate(a, p)) return *refused;
  return commit(std::move(p), t);
}

}  // namespace lensroom::server
