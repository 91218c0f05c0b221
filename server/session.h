#pragma once
// A session: the scene (datasets, every user's lens, view and regions, the sculpt region), the
// users who may log in, the lens control and lock state, and the authority table.
//
// State changes only through apply(actor, input, t): a pure function of (state, input, session
// time): no clock, no randomness, no I/O, so a journal of accepted inputs with their times replays
// to the same state. Every input is validated (protocol/messages), turned into a Proposal of
// what it would change, and every effect of it authorised and held to the locks by gate() (which
// consults the authority table through authorize()) before commit() writes anything; a refused
// input changes nothing.
//
// Frames never see a half-applied input: snapshot() copies the state into an immutable
// FrameSnapshot.
//
// Threading: not thread-safe. The server guards its one Session with Shared::mutex
// (server/server.h); tests use it from one thread.
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/messages.h"
#include "renderer/core/renderer.h"
#include "renderer/core/scene.h"
#include "server/authority.h"

namespace lensroom::server {

struct SessionUser {
  std::string id;
  std::string name;
  std::string role;              // radiologist, surgeon, observer
  std::string token;             // the token (given to the session; it keeps only the digest)
  std::string tokenSha256 = {};  // or its SHA-256, 32 raw bytes (server/token.h)
};

// View ids on the wire: 0 is the shared bird's-eye view, then one per lens-holding user in the
// order of the session's users (observers have no view of their own).
using ViewId = std::uint32_t;
inline constexpr ViewId kBirdseyeViewId = 0;
// The scene user that stands for the bird's-eye camera inside its snapshots.
inline constexpr const char* kBirdseyeUserId = "__birdseye";

struct ApplyResult {
  std::optional<protocol::ProtocolError> error;     // set: refused, nothing changed
  std::vector<ViewId> dirtyViews;                   // views whose image may have changed
  bool stateChanged = false;                        // the state message changed (broadcast it)
  std::optional<std::vector<ViewId>> subscription;  // subscribe: the views, in order, no repeats
  std::optional<ViewId> store;                      // store_view: the view to store (allowed)
  bool ok() const { return !error.has_value(); }
};

// The most saved sculpt poses a session keeps (the stress suite holds 10^4).
inline constexpr std::size_t kMaxSculptPoses = 20000;

// What one user may make the server hold or render, whatever the authority table allows
// (ServerConfig "limits"; docs in protocol/README.md "Limits").
struct SessionLimits {
  std::size_t maxTracePoses = 300;  // poses in one lens's trace (a long span samples sparser)
  std::size_t maxSculptUndo = 256;  // undo steps kept (the oldest goes first)
  std::int64_t maxViewportPixels = 1920 * 1080;  // width * height of any view, the bird's-eye too
  TimeUs controlGraceUs =
      30 * kMicrosPerSecond;  // control outlives its holder's connection this long
  bool operator==(const SessionLimits&) const = default;
};

class Session {
 public:
  // Users not in `scene` get a copy of the scene's first user (lens, camera, regions) under their
  // id; scene users no login names are dropped; observers get no scene user. Throws
  // std::invalid_argument for duplicate ids or tokens, an unknown role, or an empty scene.
  Session(Scene scene, std::vector<SessionUser> users,
          AuthorityTable table = AuthorityTable::defaults(), SessionLimits limits = {});

  ApplyResult apply(const std::string& actorId, const protocol::Body& input, TimeUs t);

  // Presence: whether a user has a connection now, and since when (session time) one without a
  // connection has had none. Not journalled state: it changes no frame. A control held by a user
  // who has had no connection for limits().controlGraceUs ends (expiredControls, then a
  // release_control applied for the holder, which the journal records like any input).
  void setConnected(const std::string& userId, bool connected, TimeUs t);
  // A server starts serving the session at `t`: nobody is connected, and absence counts from t.
  void resetPresence(TimeUs t);
  bool connected(const std::string& userId) const;
  // The lens users whose controller has had no connection since before `t - controlGraceUs`:
  // (lens owner, controller) pairs.
  std::vector<std::pair<std::string, std::string>> expiredControls(TimeUs t) const;
  const SessionLimits& limits() const { return limits_; }

  FrameSnapshot snapshot(ViewId view, TimeUs t) const;
  // True while the view's image changes with time alone (a trace fading, a sub-volume shrinking,
  // a 4D dataset playing): the scheduler keeps such a view dirty until it ends.
  bool animating(ViewId view, TimeUs t) const;

  nlohmann::json stateJson(TimeUs t) const;
  nlohmann::json welcomeJson(const std::string& userId, TimeUs t) const;
  // The patient (the first dataset that names one) and every DICOM series of the scene, for
  // welcome.study; null when no dataset carries study attributes. The server adds it only for
  // the roles of its config's patient_info_roles.
  nlohmann::json studyJson() const;

  // The user whose token digest equals the presented token's, compared in constant time against
  // every user (no early exit).
  const SessionUser* userByToken(const std::string& token) const;
  const SessionUser* user(const std::string& id) const;
  const std::vector<SessionUser>& users() const { return users_; }
  std::vector<ViewId> viewIds() const;
  std::optional<ViewId> viewOfUser(const std::string& userId) const;
  std::string viewName(ViewId v) const;  // "birdseye" or the user id
  const Scene& scene() const { return scene_; }
  const AuthorityTable& table() const { return table_; }
  std::optional<std::string> controllerOf(const std::string& userId) const;
  bool depthOnly(const std::string& userId) const;
  std::size_t undoDepth() const { return undo_.size(); }
  std::size_t redoDepth() const { return redo_.size(); }

  // The authority check of one effect: the table's rule for (actor role, action, target) plus the
  // control state it may require. target: a user id, or nullopt for the session. Refusals carry
  // the rule. Inputs reach it through gate(), which checks every effect an input has.
  struct Authorisation {
    std::optional<protocol::ProtocolError> error;
    unsigned constraints = 0;
    std::string rule;
  };
  Authorisation authorize(const SessionUser& actor, Action action,
                          const std::optional<std::string>& targetUserId) const;

  // Checkpoints (server/session_checkpoint.cpp), the durable session that a journal's snapshot
  // file and segment headers hold; a FrameSnapshot (snapshot()) is what one frame draws. A
  // checkpoint is everything apply() changes (the scene's users and
  // sculpt region, the undo/redo stacks, control and locks, the bird's-eye camera) as one JSON
  // document, and its inverse. Datasets are reloaded from the scene document relative to
  // `baseDir`. Throws std::runtime_error for a document that does not fit this session's users.
  nlohmann::json checkpointJson() const;
  void restoreCheckpoint(const nlohmann::json& doc, const std::filesystem::path& baseDir);

 private:
  struct SculptOp {
    enum class Kind { Save, Clear } kind = Kind::Save;
    std::vector<Solid> solids;  // Save: the one solid; Clear: everything cleared
  };
  struct LensAuthority {
    std::optional<std::string> controller;
    bool depthOnly = false;
    // Under depth_only, the pose the lock was set at: every later pose is projected onto the lens
    // axis through it, so no sequence of moves can drift off the axis or turn the lens.
    std::optional<Pose> depthAnchor;
  };
  // What an input would leave behind, before anything is written: copies of the lens users it
  // changes and the shared state it touches. gate() derives every effect from it (a moved,
  // resized or reshaped lens, other regions, a camera, locks, the sculpt region, the bird's-eye
  // view), authorises each against the table and constrains moves to the locks; only then does
  // commit() write it. No input changes a lens user or the shared state another way.
  struct Proposal {
    std::map<std::string, User> lenses;
    std::map<std::string, bool> depthOnly;  // lock inputs: the new depth_only flag
    bool sculpt = false;                    // the sculpt region or its undo history changes
    bool birdseye = false;                  // the bird's-eye camera or viewport changes
    User& lens(const Session& s, const std::string& id);  // a copy of the user to edit
  };
  std::optional<ApplyResult> gate(const SessionUser& actor, Proposal& p) const;
  ApplyResult commit(Proposal p, TimeUs t);
  Pose constrainToLocks(const std::string& id, const User& current, const Pose& requested) const;
  void trimUndo();

  User* lensUser(const std::string& id);
  const User* lensUser(const std::string& id) const;
  std::vector<ViewId> allViews() const;
  ApplyResult refuse(protocol::ErrorCode code, std::string field, std::string message,
                     std::string rule = "") const;
  // Resolves "target" (absent: the actor) to a user with a lens; error when there is none.
  std::optional<std::string> resolveLensTarget(const SessionUser& actor, const protocol::Target& t,
                                               ApplyResult* err) const;
  std::optional<ViewId> resolveView(const SessionUser& actor, const std::string& name) const;
  // Every input on a lens opens with this: `target` resolved (absent: the actor's own lens) and
  // `action` on it authorised, or nothing with the refusal in *refused.
  struct LensAct {
    std::string id;
    User* user = nullptr;
    unsigned constraints = 0;  // of the rule (Constraint bits)
    std::string rule;
  };
  std::optional<LensAct> actOnLens(const SessionUser& actor, const protocol::Target& target,
                                   Action action, ApplyResult* refused);
  // What an input that changed user `id`'s lens or regions answers: every view that shows the
  // lens is dirty (dirtyLens: the owner's, the bird's-eye view, any that lists it), and the state
  // message changed.
  ApplyResult lensChanged(const std::string& id) const;
  // The same for an input on a view (camera, viewport, subscribe); refusals name `field`.
  std::optional<ViewId> actOnView(const SessionUser& actor, const std::string& name, Action action,
                                  const std::string& field, ApplyResult* refused) const;
  // Marks every view that shows the lens of `id` dirty (what the lens shows changed).
  void dirtyLens(const std::string& id, ApplyResult* r) const;

  ApplyResult applyPose(const SessionUser& a, const protocol::LensPose& m, TimeUs t);
  ApplyResult applyNudge(const SessionUser& a, const protocol::LensNudge& m, TimeUs t);
  ApplyResult applySlice(const SessionUser& a, const protocol::SliceScroll& m, TimeUs t);
  ApplyResult applyAssignment(const SessionUser& a, const protocol::SetAssignment& m, TimeUs t);
  ApplyResult applyPresetMsg(const SessionUser& a, const protocol::SetPreset& m, TimeUs t);
  ApplyResult applyTrace(const SessionUser& a, const protocol::TraceSettings& m, TimeUs t);
  ApplyResult applySliceHistory(const SessionUser& a, const protocol::SliceHistorySettings& m,
                                TimeUs t);
  ApplyResult applySculpt(const SessionUser& a, const protocol::Sculpt& m);
  ApplyResult applyCamera(const SessionUser& a, const protocol::CameraSet& m, TimeUs t);
  ApplyResult applyViewport(const SessionUser& a, const protocol::ViewportSet& m, TimeUs t);
  std::optional<ApplyResult> checkViewport(const Viewport& vp) const;
  ApplyResult applySubscribe(const SessionUser& a, const protocol::Subscribe& m) const;
  ApplyResult applyStoreView(const SessionUser& a, const protocol::StoreView& m) const;
  ApplyResult applyTake(const SessionUser& a, const protocol::TakeControl& m);
  ApplyResult applyRelease(const SessionUser& a, const protocol::ReleaseControl& m);
  ApplyResult applyLock(const SessionUser& a, const protocol::LockDof& m, TimeUs t);
  ApplyResult releaseControl(const std::string& lensUserId);
  ApplyResult applyCopy(const SessionUser& a, const protocol::CopyLens& m, TimeUs t);
  ApplyResult applyShape(const SessionUser& a, const protocol::LensShape& m, TimeUs t);

  Scene scene_;
  std::vector<SessionUser> users_;
  AuthorityTable table_;
  SessionLimits limits_;
  TimeUs startUs_ = 0;  // when this server's clock started (presence counts from it)
  std::map<std::string, LensAuthority> authority_;  // by lens-holding user id
  std::map<std::string, bool> connected_;           // presence
  std::map<std::string, TimeUs> absentSince_;       // users without a connection: since when
  Camera birdseyeCamera_;
  Viewport birdseyeViewport_;
  RegionSet birdseyeRegions_;
  std::vector<SculptOp> undo_, redo_;
};

}  // namespace lensroom::server
