// The inputs on views (camera, viewport, subscribe) and the frames a view shows.
#include "server/session.h"

#include <algorithm>

namespace lensroom::server {

using protocol::ErrorCode;
using protocol::ProtocolError;

namespace {

// The same refusal, reported at `field` (the member that named the view).
ApplyResult refuseAt(ApplyResult r, const std::string& field) {
  if (r.error && r.error->code != ErrorCode::Internal) r.error->field = field;
  return r;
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

// ---- views -------------------------------------------------------------------------------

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

// Storing a view sends its image out of the session: the actor must be allowed to watch the
// view and to store into the study (both rules named when refused). Nothing changes here; the
// server renders and stores (server/store.h).
ApplyResult Session::applyStoreView(const SessionUser& a, const protocol::StoreView& m) const {
  ApplyResult refused;
  const auto view = actOnView(a, m.view, Action::WatchView, "/view", &refused);
  if (!view) return refused;
  const Authorisation auth = authorize(a, Action::StoreView, std::nullopt);
  if (auth.error)
    return refuse(auth.error->code, auth.error->field, auth.error->message, auth.rule);
  ApplyResult r;
  r.store = *view;
  return r;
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

}  // namespace lensroom::server
