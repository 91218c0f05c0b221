#pragma once
// Protocol v1 messages (protocol/README.md): every client message parsed and validated into a
// typed struct before it may touch any state, and the builders of the server's JSON messages.
// No GL, no sockets, no scene: names (datasets, presets, users) are checked for shape here and
// for existence by the session.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include "protocol/version.h"

namespace lensroom::protocol {

// Every error a server sends names one of these codes (README.md lists when each is sent).
enum class ErrorCode {
  BadJson,               // not JSON text
  BadMessage,            // not an object, no "type", a binary message
  UnknownType,           // "type" is not a message of this protocol
  BadField,              // a member has the wrong type, range or length, or is unknown
  BadQuaternion,         // a quaternion that is not unit length within the tolerance
  TooLarge,              // the message exceeds the size cap (the connection is closed, 1009)
  NotAuthenticated,      // anything but hello before hello (the connection is closed, 1008)
  AlreadyAuthenticated,  // a second hello
  BadVersion,            // hello with another protocol version (closed, 1008)
  BadToken,              // hello with an unknown token (closed, 1008)
  AuthTimeout,           // no hello within the time limit (closed, 1008)
  RateLimited,           // messages over the per-connection rate were dropped
  Denied,                // the authority table refuses the action (the rule is named)
  DofLocked,             // the action would move a locked degree of freedom
  NotInControl,          // acting on another user's lens without holding its control
  UnknownTarget,         // no such user (or the user has no lens)
  UnknownView,           // no such view
  UnknownName,           // no such dataset, transfer function or preset
  Unavailable,           // nothing to undo / redo, control already held by someone else
  Replaced,              // another connection of the same user authenticated (then closed, 4001)
  StoreFailed,           // store_view: the PACS did not store the view (its answer is named)
  Internal,              // a server bug; the message changed nothing
};
const char* errorCodeName(ErrorCode c);

// The close code of a connection replaced by a newer one of the same user (4000-4999 are the
// application's own codes).
inline constexpr int kCloseReplaced = 4001;

struct ProtocolError {
  ErrorCode code = ErrorCode::Internal;
  std::string field;    // JSON pointer of the offending member ("" when the whole message)
  std::string message;  // human-readable, names the field and what was expected
  std::string rule;     // the authority rule for Denied / DofLocked / NotInControl
};

// Validation limits (the server's config sets them; these are the defaults).
struct Limits {
  std::size_t maxStringBytes = 256;  // any string member
  std::size_t maxViews = 16;         // views in one subscribe
  int maxViewportSide = 4096;        // pixels
  double maxCoordinateMm = 1e5;      // |position| components, camera points
  double maxLensSizeMm = 1e4;
};

// Quaternions must be unit length within this (the same rule as scene files): a badly scaled
// quaternion is a bug in the sender, not noise.
inline constexpr double kQuaternionTolerance = 1e-3;

// Region and mode names as the wire spells them (the order of renderer/core's enums).
const std::vector<std::string>& regionNames();  // context, trace, sculpt, focus
const std::vector<std::string>& modeNames();    // volume, slice, subvolume, hidden
const std::vector<std::string>& shapeNames();   // box, cylinder, sphere
inline constexpr const char* kBirdseyeView = "birdseye";

// "target" absent: the sender's own lens / view.
using Target = std::optional<std::string>;

// User ids: 1 to 32 characters of a-z, 0-9, '_' and '-'. They name files and folders (replay
// writes one per user), so the config, the journal and the checkpoint all hold them to it.
inline constexpr std::size_t kMaxUserIdBytes = 32;
inline constexpr const char* kUserIdRule = "1 to 32 characters of a-z, 0-9, _ and -";
bool isValidUserId(std::string_view id);

// A client's string quoted in an error message: at most `maxBytes` bytes (whole UTF-8
// sequences), with "..." when it was cut, so that an error never echoes a large input back.
inline constexpr std::size_t kMaxQuotedBytes = 40;
// An error's field and message are cut to these many bytes.
inline constexpr std::size_t kMaxErrorFieldBytes = 128;
inline constexpr std::size_t kMaxErrorMessageBytes = 400;
std::string quoteClient(std::string_view s, std::size_t maxBytes = kMaxQuotedBytes);

// Each message body compares equal member by member (round-trip tests hold builders to the parser).
struct Hello {
  int protocol = kProtocolVersion;
  std::string token{};
  std::string name{};
  bool operator==(const Hello&) const = default;
};
// An absolute pose (a tracker): world mm and a unit quaternion [w, x, y, z].
struct LensPose {
  Target target{};
  glm::dvec3 position{0.0};
  glm::dquat orientation{1.0, 0.0, 0.0, 0.0};
  std::int64_t deviceTimeUs = 0;  // the tracker's own clock (informational, journalled)
  bool operator==(const LensPose&) const = default;
};
// A relative move (mouse, keys) in the lens's own frame: x right, y up, z depth (the lens axis).
struct LensNudge {
  Target target{};
  glm::dvec3 translateMm{0.0};
  glm::dvec3 rotateRad{0.0};  // about the lens's local x, y, z, applied in that order
  bool operator==(const LensNudge&) const = default;
};
// The focus slice depth (fraction of the lens depth): relative `delta` or absolute `depth`.
struct SliceScroll {
  Target target{};
  std::optional<double> delta{};
  std::optional<double> depth{};
  bool operator==(const SliceScroll&) const = default;
};
struct SetAssignment {
  Target target{};
  std::string region{};
  std::optional<std::string> mode{};
  std::optional<std::string> dataset{};
  std::optional<std::string> transferFunction{};
  std::optional<double> sliceDepth{};
  std::optional<std::array<double, 2>> subvolume{};
  std::optional<bool> subvolumeFromHistory{};
  std::optional<bool> chromadepth{};
  std::optional<bool> shading{};
  bool operator==(const SetAssignment&) const = default;
};
struct SetPreset {
  Target target{};
  std::string name{};
  std::optional<std::string> context{}, contextTf{}, focus{}, focusTf{};
  bool operator==(const SetPreset&) const = default;
};
struct TraceSettings {
  Target target{};
  std::optional<double> spanS{};
  std::optional<bool> paused{};
  std::optional<bool> enabled{};
  std::optional<double> wUser{};
  std::optional<bool> distanceWeight{};
  std::optional<double> distanceFalloffMm{};  // (0, 1e5]: where the distance weight reaches 1
  bool operator==(const TraceSettings&) const = default;
};
struct Sculpt {
  enum class Action { Save, Undo, Redo, Clear };
  Action action = Action::Save;
  bool operator==(const Sculpt&) const = default;
};
// view: "self" (default), "birdseye" or a user id.
struct CameraSet {
  std::string view = "self";
  std::optional<std::string> projection{};
  std::optional<glm::dvec3> eye{}, target{}, up{};
  std::optional<double> fovYDeg{}, orthoHeightMm{};
  bool operator==(const CameraSet&) const = default;
};
struct ViewportSet {
  std::string view = "self";
  int width = 0;
  int height = 0;
  bool operator==(const ViewportSet&) const = default;
};
// Replaces the set of views this connection receives frames for.
struct Subscribe {
  std::vector<std::string> views{};
  bool operator==(const Subscribe&) const = default;
};
struct TakeControl {
  std::string target{};
  bool operator==(const TakeControl&) const = default;
};
struct ReleaseControl {
  std::string target{};
  bool operator==(const ReleaseControl&) const = default;
};
// Sets the target lens's locks (all false: unlocked). depthOnly: only translation along the lens
// axis stays free (every rotation and the two translations across the axis are locked).
struct LockDof {
  std::string target{};
  std::array<bool, 3> translation{false, false, false};  // world x, y, z
  std::array<bool, 3> rotation{false, false, false};     // about the lens's local x, y, z
  bool depthOnly = false;
  bool operator==(const LockDof&) const = default;
};
// The lens's shape and size (mm along its local x, y, z; a cylinder's and a sphere's x and y are
// diameters): at least one of the two.
struct LensShape {
  Target target{};
  std::optional<std::string> shape{};
  std::optional<glm::dvec3> sizeMm{};
  bool operator==(const LensShape&) const = default;
};
// The span of the user's slice history: the sub-volume from history reaches from the oldest
// slice viewed within it to the newest (the studies' FCP and FBCP conditions set it).
struct SliceHistorySettings {
  Target target{};
  double spanS = 2.0;  // [0, 3600]
  bool operator==(const SliceHistorySettings&) const = default;
};
// "Start where I am": copies the sender's lens pose, shape and size onto the target's lens.
struct CopyLens {
  std::string target{};
  // Also the sender's focus assignment (dataset, transfer function, mode, slice and sub-volume
  // settings): the target starts with the same rendering as well as the same pose.
  bool assignment = false;
  bool operator==(const CopyLens&) const = default;
};

// Stores the view's current full-quality image in the study it shows, as a DICOM Secondary
// Capture sent to the PACS (STOW-RS). Answered by a `stored` message, or an error, when done.
struct StoreView {
  std::string view = "self";
  bool operator==(const StoreView&) const = default;
};

using Body =
    std::variant<Hello, LensPose, LensNudge, SliceScroll, SetAssignment, SetPreset, TraceSettings,
                 Sculpt, CameraSet, ViewportSet, Subscribe, TakeControl, ReleaseControl, LockDof,
                 CopyLens, LensShape, SliceHistorySettings, StoreView>;
// The wire "type" of a message body ("lens_pose", ...).
const char* messageTypeName(const Body& b);

struct ClientMessage {
  std::optional<std::int64_t> seq;  // the client's sequence number, echoed in acks and errors
  std::string type;
  Body body;
  nlohmann::json raw;  // the validated document (what a journal records)
};

// Continuous inputs (poses, nudges, camera drags, slice scrolls) coalesce and are not acknowledged;
// their progress shows as the last input sequence number in frame headers.
bool isContinuous(const Body& b);

struct ParseResult {
  std::optional<ClientMessage> message;
  ProtocolError error;              // when !message
  std::optional<std::int64_t> seq;  // the seq of a refused message, when it could be read
};

// Parses and validates one text message. Never throws.
ParseResult parseClientMessage(std::string_view text, const Limits& limits = {});
// The same from a parsed document (journal replay).
ParseResult parseClientDocument(const nlohmann::json& doc, const Limits& limits = {});

// The wire form of a client message (what a client sends), the inverse of parseClientDocument():
// parsing toJson(body, seq) gives `body` and `seq` back. Members the parser would default are left
// out (no target: the sender's own; a zero device time; no depth_only).
nlohmann::json toJson(const Body& body, std::optional<std::int64_t> seq = std::nullopt);

// Server messages.
nlohmann::json errorMessage(const ProtocolError& e, std::optional<std::int64_t> seq);
nlohmann::json ackMessage(std::int64_t seq);

}  // namespace lensroom::protocol
