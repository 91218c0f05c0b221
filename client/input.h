#pragma once
// The client's input layer: a pure mapping from abstract key, mouse and wheel events to protocol v1
// messages (protocol/README.md). No window, no socket: the GLFW window feeds it events and sends
// what it returns; tests feed it synthetic events.
//
// Continuous inputs (lens moves, slice scrolls) are accumulated and leave only through flush(),
// which the window calls once per displayed frame: poses go out at most at the display rate.
// Discrete actions (modes, presets, sculpt, trace, control) are returned at once.
// Sequence numbers are added by the connection (ClientSession::send), not here.
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include "protocol/messages.h"

namespace lensroom::client {

// Modifier bits (the values of GLFW_MOD_*, so the window passes GLFW's mods through).
enum Mod : int { kModShift = 0x1, kModControl = 0x2, kModAlt = 0x4 };
// Keys use GLFW's key codes (GLFW_KEY_*: printable keys are their upper-case ASCII codes).
// Mouse buttons: 0 left, 1 right, 2 middle (GLFW_MOUSE_BUTTON_*).

// A view's camera (the state's "camera").
struct ViewCameraState {
  bool orthographic = false;
  glm::dvec3 eye{0.0, -400.0, 0.0}, target{0.0}, up{0.0, 0.0, 1.0};
  double fovYDeg = 30.0, orthoHeightMm = 250.0;
  bool operator==(const ViewCameraState&) const = default;
};

// What the mapping needs to know about the session (from welcome and the latest state).
struct InputContext {
  std::string selfId;                  // this user's id ("" before welcome)
  std::string role;                    // this user's role
  std::vector<std::string> userIds;    // every user with a lens (state order), self included
  std::vector<std::string> presets;    // welcome "presets"
  std::vector<std::string> viewNames;  // the views this client can switch between
  // The acted-on lens (the target's, or one's own) and the shown view's camera.
  glm::dquat lensOrientation{1.0, 0.0, 0.0, 0.0};
  glm::dvec3 cameraRight{1, 0, 0}, cameraUp{0, 0, 1};
  double mmPerPixel = 0.25;  // of the shown view at the window's size
  // The shown view's camera as the state gives it, the view as a camera message names it
  // ("self", "birdseye" or a user id), and the camera it had when this client first saw it.
  ViewCameraState camera;
  std::string cameraView = "self";
  std::optional<ViewCameraState> initialCamera;
  std::string lensShape = "cylinder";  // the acted-on lens's shape and size (mm)
  glm::dvec3 lensSizeMm{20.0, 20.0, 40.0};
  std::string focusMode = "volume";  // the acted-on lens's focus region mode
  std::string contextMode = "volume";
  std::string sculptMode = "hidden";  // the sculpted region's mode (hidden: carved out)
  bool focusChromadepth = false;
  glm::dvec2 focusSubvolume{0.0, 1.0};  // front and back plane (fractions of the lens depth)
  bool traceEnabled = true, tracePaused = false, traceDistanceWeight = true;
  double traceSpanS = 3.0, traceWUser = 0.5;
  double sliceSpanS = 2.0;      // the slice history's span (the sub-volume from history)
  bool controlsTarget = false;  // this user holds control of the target's lens
};

// Tunables of the mapping (the key map in the README and the F1 overlay states them).
struct InputTuning {
  double wheelMmPerStep = 2.0;  // one wheel notch moves the lens this far along its axis
  double radPerPixel = 0.01;    // Shift-drag (tilt) and Ctrl-drag (twist) rotation
  double sliceStep = 0.05;      // Up/Down: fraction of the lens depth per key press
  double spanStepS = 0.5;       // [ and ]: trace span (Shift: the slice history's)
  double wUserStep = 0.1;       // - and =: trace weight w_user (Shift: wUserFineStep)
  double wUserFineStep = 0.01;
  double planeStep = 0.05;  // numeric pad 9/3 and 8/2: the sub-volume's front and back plane
  double sizeStep = 0.1;    // , and .: the lens 10 % smaller / larger
  double orbitRadPerPixel = 0.005;  // right drag: the camera about its target
  double orbitKeyRad = 0.05;        // Ctrl + arrows
  double zoomPerPixel = 0.005;      // Shift + right drag: distance (or view height) x e^(dy k)
  double zoomKeyFactor = 0.9;       // Ctrl + Shift + up / down
};

// Local UI actions the window handles itself (no message).
enum class UiAction { None, ToggleKeyMap, ToggleHud, SaveStill, StoreView, Quit };

struct InputResult {
  std::vector<nlohmann::json> messages;  // discrete messages to send now (protocol::toJson)
  UiAction ui = UiAction::None;
  std::optional<std::string> switchView;  // show (and subscribe to) this view name
};

class InputMapper {
 public:
  explicit InputMapper(InputTuning tuning = {}) : tuning_(tuning) {}

  // Key presses (and repeats); releases are ignored.
  InputResult key(int key, int mods, const InputContext& ctx);
  void mouseButton(int button, bool pressed, int mods);
  // Cursor position in window pixels (y down); drags with the left button move or rotate the lens.
  void mouseMove(double x, double y, int mods, const InputContext& ctx);
  // Wheel notches (positive away from the user: deeper).
  void scroll(double dy, const InputContext& ctx);

  // The accumulated continuous input as at most one lens_nudge, one slice_scroll and one camera
  // message (in that order); nothing when nothing moved. Call once per displayed frame.
  std::vector<nlohmann::json> flush();

  // The lens acted on: "" (one's own) or another user's id, chosen with the number keys.
  const std::string& target() const { return target_; }
  // The same as a message names it (none: one's own lens).
  protocol::Target messageTarget() const;
  const InputTuning& tuning() const { return tuning_; }
  // The index in InputContext::viewNames of the view shown (V cycles from it).
  void setViewIndex(int index);

 private:
  InputTuning tuning_;
  std::string target_;
  bool leftDown_ = false;
  std::optional<glm::dvec2> lastCursor_;
  glm::dvec3 pendingTranslate_{0.0};  // lens frame, mm
  glm::dvec3 pendingRotate_{0.0};     // lens axes, rad
  double pendingSlice_ = 0.0;
  int presetIndex_ = -1;  // the preset last chosen with P (-1: none yet)
  int viewIndex_ = 0;
  // Camera manipulation (right drag orbits, Ctrl + right drag pans, Shift + right drag zooms):
  // the camera this client is moving, kept while the state shows it or one this client sent, and
  // taken from the state again when someone else moved it or another view is shown.
  bool rightDown_ = false;
  std::optional<ViewCameraState> camera_;
  ViewCameraState baseline_;  // the state's camera when camera_ was taken from it
  std::string cameraView_;
  std::deque<ViewCameraState> sentCameras_;  // the last few this client sent
  bool cameraDirty_ = false;
  ViewCameraState& cameraFor(const InputContext& ctx);
  void orbit(double yaw, double pitch);
  void pan(double dxPixels, double dyPixels, double mmPerPixel);
  void zoom(double factor);
};

// Cycles through `list` from `current` by `step` (wrapping); the first entry when `current` is not
// in it; "" for an empty list.
std::string cycle(const std::vector<std::string>& list, const std::string& current, int step);

// The key map as lines "KEYS  what it does" (the F1 overlay and the README print this).
std::vector<std::string> keyMapLines();

}  // namespace lensroom::client
