#include "client/input.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

namespace lensroom::client {
namespace {

using nlohmann::json;
namespace proto = protocol;

double clampAbs(double v, double m) {
  return std::clamp(v, -m, m);
}

}  // namespace

std::string cycle(const std::vector<std::string>& list, const std::string& current, int step) {
  if (list.empty()) return "";
  const auto it = std::find(list.begin(), list.end(), current);
  if (it == list.end()) return list.front();
  const long n = static_cast<long>(list.size());
  const long i = ((it - list.begin()) + step % n + n) % n;
  return list[static_cast<std::size_t>(i)];
}

proto::Target InputMapper::messageTarget() const {
  return target_.empty() ? proto::Target() : proto::Target(target_);
}

ViewCameraState& InputMapper::cameraFor(const InputContext& ctx) {
  const bool sentByUs =
      std::find(sentCameras_.begin(), sentCameras_.end(), ctx.camera) != sentCameras_.end();
  if (!camera_ || cameraView_ != ctx.cameraView ||
      !(ctx.camera == baseline_ || ctx.camera == *camera_ || sentByUs)) {
    camera_ = ctx.camera;
    baseline_ = ctx.camera;
    cameraView_ = ctx.cameraView;
    sentCameras_.clear();
  }
  return *camera_;
}

void InputMapper::orbit(double yaw, double pitch) {
  ViewCameraState& c = *camera_;
  const glm::dvec3 offset = c.eye - c.target;
  if (glm::length(offset) < 1e-9 || glm::length(c.up) < 1e-9) return;
  const glm::dvec3 up = glm::normalize(c.up);
  const glm::dvec3 right = glm::cross(-offset, up);
  if (glm::length(right) < 1e-9) return;
  // A turntable: about the camera's up (around the target), then about its right (from above or
  // below), short of looking along the up axis, so the horizon stays level.
  const glm::dvec3 turned = glm::angleAxis(yaw, up) * offset;
  const glm::dvec3 tilted = glm::angleAxis(pitch, glm::normalize(glm::cross(-turned, up))) * turned;
  const double along = std::fabs(glm::dot(glm::normalize(tilted), up));
  c.eye = c.target + (along < 0.995 ? tilted : turned);
  cameraDirty_ = true;
}

void InputMapper::pan(double dxPixels, double dyPixels, double mmPerPixel) {
  ViewCameraState& c = *camera_;
  const glm::dvec3 fwd = c.target - c.eye;
  const glm::dvec3 right = glm::cross(fwd, c.up);
  if (glm::length(fwd) < 1e-9 || glm::length(right) < 1e-9) return;
  const glm::dvec3 r = glm::normalize(right), u = glm::normalize(glm::cross(r, fwd));
  // The scene follows the cursor: the camera moves the other way (window y grows downwards).
  const glm::dvec3 move = (-r * dxPixels + u * dyPixels) * mmPerPixel;
  c.eye += move;
  c.target += move;
  cameraDirty_ = true;
}

void InputMapper::zoom(double factor) {
  ViewCameraState& c = *camera_;
  if (c.orthographic) {
    c.orthoHeightMm = std::clamp(c.orthoHeightMm * factor, 1e-2, 1e4);
  } else {
    const glm::dvec3 offset = c.eye - c.target;
    const double d = glm::length(offset);
    if (d < 1e-9) return;
    c.eye = c.target + offset * (std::clamp(d * factor, 1.0, 1e4) / d);
  }
  cameraDirty_ = true;
}

InputResult InputMapper::key(int key, int mods, const InputContext& ctx) {
  InputResult r;
  const bool shift = (mods & kModShift) != 0;
  const bool arrow =
      key == GLFW_KEY_LEFT || key == GLFW_KEY_RIGHT || key == GLFW_KEY_UP || key == GLFW_KEY_DOWN;
  if ((mods & kModControl) != 0 && arrow) {
    // Ctrl + arrows turn the shown view's camera about its target; with Shift, up and down zoom.
    cameraFor(ctx);
    const double a = tuning_.orbitKeyRad;
    if (shift && (key == GLFW_KEY_UP || key == GLFW_KEY_DOWN)) {
      zoom(key == GLFW_KEY_UP ? tuning_.zoomKeyFactor : 1.0 / tuning_.zoomKeyFactor);
    } else if (key == GLFW_KEY_LEFT || key == GLFW_KEY_RIGHT) {
      orbit(key == GLFW_KEY_LEFT ? a : -a, 0.0);
    } else {
      orbit(0.0, key == GLFW_KEY_UP ? a : -a);
    }
    return r;
  }
  if (key == GLFW_KEY_R) {
    // Reset the shown view's camera to the one it had when this client first saw it.
    if (ctx.initialCamera) {
      cameraFor(ctx) = *ctx.initialCamera;
      cameraDirty_ = true;
    }
    return r;
  }
  auto msg = [&](const proto::Body& b) { r.messages.push_back(proto::toJson(b)); };
  const proto::Target t = messageTarget();
  auto trace = [&] { return proto::TraceSettings{.target = t}; };
  const std::vector<std::string>& modes = proto::modeNames();
  switch (key) {
    case GLFW_KEY_F1:
      r.ui = UiAction::ToggleKeyMap;
      break;
    case GLFW_KEY_H:
      r.ui = UiAction::ToggleHud;
      break;
    case GLFW_KEY_ESCAPE:
      r.ui = UiAction::Quit;
      break;
    case GLFW_KEY_F12:
      r.ui = UiAction::SaveStill;
      break;
    case GLFW_KEY_F9:
      r.ui = UiAction::StoreView;  // the app sends store_view for the view it shows
      break;
    case GLFW_KEY_UP:
    case GLFW_KEY_PAGE_UP:
      pendingSlice_ -= tuning_.sliceStep;
      break;  // towards the lens's front
    case GLFW_KEY_DOWN:
    case GLFW_KEY_PAGE_DOWN:
      pendingSlice_ += tuning_.sliceStep;
      break;
    case GLFW_KEY_M:
      msg(proto::SetAssignment{
          .target = t, .region = "focus", .mode = cycle(modes, ctx.focusMode, shift ? -1 : 1)});
      break;
    case GLFW_KEY_N:
      msg(proto::SetAssignment{
          .target = t, .region = "context", .mode = cycle(modes, ctx.contextMode, shift ? -1 : 1)});
      break;
    case GLFW_KEY_P:
      if (!ctx.presets.empty()) {
        presetIndex_ = presetIndex_ < 0 ? (shift ? static_cast<int>(ctx.presets.size()) - 1 : 0)
                                        : presetIndex_ + (shift ? -1 : 1);
        const int n = static_cast<int>(ctx.presets.size());
        presetIndex_ = ((presetIndex_ % n) + n) % n;
        msg(proto::SetPreset{.target = t,
                             .name = ctx.presets[static_cast<std::size_t>(presetIndex_)]});
      }
      break;
    case GLFW_KEY_O:
      // Reveal what was carved (the sculpted region shown as a volume) or carve it again;
      // Shift cycles the region's modes.
      msg(proto::SetAssignment{.target = t,
                               .region = "sculpt",
                               .mode = shift ? cycle(modes, ctx.sculptMode, 1)
                                       : ctx.sculptMode == "hidden" ? std::string("volume")
                                                                    : std::string("hidden")});
      break;
    case GLFW_KEY_S:
      msg(proto::Sculpt{proto::Sculpt::Action::Save});
      break;
    case GLFW_KEY_Z:
      msg(proto::Sculpt{proto::Sculpt::Action::Undo});
      break;
    case GLFW_KEY_Y:
      msg(proto::Sculpt{proto::Sculpt::Action::Redo});
      break;
    case GLFW_KEY_X:
      if (shift) msg(proto::Sculpt{proto::Sculpt::Action::Clear});  // Shift: no accidental clears
      break;
    case GLFW_KEY_T: {
      auto m = trace();
      m.enabled = !ctx.traceEnabled;
      msg(m);
      break;
    }
    case GLFW_KEY_SPACE: {
      auto m = trace();
      m.paused = !ctx.tracePaused;
      msg(m);
      break;
    }
    case GLFW_KEY_LEFT_BRACKET:
    case GLFW_KEY_RIGHT_BRACKET: {
      const double step = key == GLFW_KEY_LEFT_BRACKET ? -tuning_.spanStepS : tuning_.spanStepS;
      if (shift) {  // { and }: the slice history's span
        msg(proto::SliceHistorySettings{.target = t,
                                        .spanS = std::clamp(ctx.sliceSpanS + step, 0.0, 3600.0)});
        break;
      }
      auto m = trace();
      m.spanS = std::clamp(ctx.traceSpanS + step, 0.0, 3600.0);
      msg(m);
      break;
    }
    case GLFW_KEY_MINUS:
    case GLFW_KEY_EQUAL: {
      auto m = trace();
      const double s = shift ? tuning_.wUserFineStep : tuning_.wUserStep;
      const double step = key == GLFW_KEY_MINUS ? -s : s;
      m.wUser = std::clamp(ctx.traceWUser + step, 0.0, 1.0);
      msg(m);
      break;
    }
    case GLFW_KEY_G:
      msg(proto::SetAssignment{
          .target = t, .region = "focus", .chromadepth = !ctx.focusChromadepth});
      break;
    case GLFW_KEY_D: {
      auto m = trace();
      m.distanceWeight = !ctx.traceDistanceWeight;
      msg(m);
      break;
    }
    case GLFW_KEY_KP_9:
    case GLFW_KEY_KP_3:
    case GLFW_KEY_KP_8:
    case GLFW_KEY_KP_2: {
      // The sub-volume's front (9 / 3) and back (8 / 2) planes, each on its own: 8 and 9 move a
      // plane towards the viewer. The planes are set explicitly, no longer from the slice history.
      const bool front = key == GLFW_KEY_KP_9 || key == GLFW_KEY_KP_3;
      const double step =
          key == GLFW_KEY_KP_9 || key == GLFW_KEY_KP_8 ? -tuning_.planeStep : tuning_.planeStep;
      double f = ctx.focusSubvolume.x, b = ctx.focusSubvolume.y;
      if (front) {
        f = std::clamp(f + step, 0.0, b);
      } else {
        b = std::clamp(b + step, f, 1.0);
      }
      msg(proto::SetAssignment{.target = t,
                               .region = "focus",
                               .subvolume = std::array<double, 2>{f, b},
                               .subvolumeFromHistory = false});
      break;
    }
    case GLFW_KEY_COMMA:
    case GLFW_KEY_PERIOD: {
      // Smaller / larger by sizeStep; with Shift along the lens axis (its depth) only.
      const double f = key == GLFW_KEY_COMMA ? 1.0 - tuning_.sizeStep : 1.0 + tuning_.sizeStep;
      glm::dvec3 size = ctx.lensSizeMm;
      if (shift) {
        size.z *= f;
      } else {
        size *= f;
      }
      msg(proto::LensShape{.target = t, .sizeMm = glm::clamp(size, 0.1, 1e4)});
      break;
    }
    case GLFW_KEY_B:
      msg(proto::LensShape{.target = t,
                           .shape = cycle(proto::shapeNames(), ctx.lensShape, shift ? -1 : 1)});
      break;
    case GLFW_KEY_K:
      // My lens onto the one acted on (Shift: with my focus assignment too).
      if (!target_.empty()) msg(proto::CopyLens{.target = target_, .assignment = shift});
      break;
    case GLFW_KEY_V:
    case GLFW_KEY_TAB:
      if (!ctx.viewNames.empty()) {
        viewIndex_ = viewIndex_ + (shift ? -1 : 1);
        const int n = static_cast<int>(ctx.viewNames.size());
        viewIndex_ = ((viewIndex_ % n) + n) % n;
        r.switchView = ctx.viewNames[static_cast<std::size_t>(viewIndex_)];
      }
      break;
    case GLFW_KEY_C:
      if (!target_.empty()) {
        if (shift)
          msg(proto::ReleaseControl{target_});
        else
          msg(proto::TakeControl{target_});
      }
      break;
    case GLFW_KEY_L:
      if (!target_.empty()) {
        // L: depth only; Shift+L: unlocked.
        msg(proto::LockDof{.target = target_, .depthOnly = !shift});
      }
      break;
    case GLFW_KEY_0:
      target_.clear();
      break;
    default:
      if (key >= GLFW_KEY_1 && key <= GLFW_KEY_9) {
        // The n-th other user with a lens (state order).
        std::vector<std::string> others;
        for (const auto& id : ctx.userIds) {
          if (id != ctx.selfId) others.push_back(id);
        }
        const auto n = static_cast<std::size_t>(key - GLFW_KEY_1);
        if (n < others.size()) target_ = others[n];
      }
      break;
  }
  return r;
}

void InputMapper::setViewIndex(int index) {
  viewIndex_ = index;
}

void InputMapper::mouseButton(int button, bool pressed, int /*mods*/) {
  if (button == GLFW_MOUSE_BUTTON_LEFT) {
    leftDown_ = pressed;
  } else if (button == GLFW_MOUSE_BUTTON_RIGHT) {
    rightDown_ = pressed;
  } else {
    return;
  }
  if (!pressed) lastCursor_.reset();
}

void InputMapper::mouseMove(double x, double y, int mods, const InputContext& ctx) {
  const glm::dvec2 p(x, y);
  if (rightDown_ && !leftDown_) {
    // The shown view's camera: orbit; Ctrl: pan; Shift: zoom (drag up: closer).
    if (lastCursor_) {
      const glm::dvec2 d = p - *lastCursor_;
      cameraFor(ctx);
      if (mods & kModControl) {
        pan(d.x, d.y, ctx.mmPerPixel);
      } else if (mods & kModShift) {
        zoom(std::exp(d.y * tuning_.zoomPerPixel));
      } else {
        orbit(-d.x * tuning_.orbitRadPerPixel, -d.y * tuning_.orbitRadPerPixel);
      }
    }
    lastCursor_ = p;
    return;
  }
  if (!leftDown_) {
    lastCursor_ = p;
    return;
  }
  if (!lastCursor_) {
    lastCursor_ = p;
    return;
  }
  const glm::dvec2 d = p - *lastCursor_;
  lastCursor_ = p;
  const glm::dquat toLens = glm::conjugate(ctx.lensOrientation);
  if (mods & kModControl) {
    // Twist about the lens axis with horizontal motion.
    pendingRotate_.z += d.x * tuning_.radPerPixel;
  } else if (mods & kModShift) {
    // Tilt: a horizontal drag turns the lens about the screen's up axis, a vertical one about the
    // screen's right axis (as if the lens were grabbed at its front), expressed in lens axes.
    const glm::dvec3 axis = ctx.cameraUp * d.x + ctx.cameraRight * d.y;
    pendingRotate_ += toLens * axis * tuning_.radPerPixel;
  } else {
    // Move in the view plane: window y grows downwards, the camera's up upwards.
    const glm::dvec3 world = (ctx.cameraRight * d.x - ctx.cameraUp * d.y) * ctx.mmPerPixel;
    pendingTranslate_ += toLens * world;
  }
}

void InputMapper::scroll(double dy, const InputContext& /*ctx*/) {
  // Along the lens axis (local z, depth): away from the viewer for a positive notch.
  pendingTranslate_.z += dy * tuning_.wheelMmPerStep;
}

std::vector<json> InputMapper::flush() {
  std::vector<json> out;
  const bool moved = glm::dot(pendingTranslate_, pendingTranslate_) > 0.0;
  const bool turned = glm::dot(pendingRotate_, pendingRotate_) > 0.0;
  if (moved || turned) {
    // The protocol's per-message ranges; a frame's worth of motion never comes near them.
    const glm::dvec3 t(clampAbs(pendingTranslate_.x, 1000.0), clampAbs(pendingTranslate_.y, 1000.0),
                       clampAbs(pendingTranslate_.z, 1000.0));
    const double pi = std::numbers::pi;
    const glm::dvec3 r(clampAbs(pendingRotate_.x, pi), clampAbs(pendingRotate_.y, pi),
                       clampAbs(pendingRotate_.z, pi));
    out.push_back(proto::toJson(
        proto::LensNudge{.target = messageTarget(), .translateMm = t, .rotateRad = r}));
  }
  if (pendingSlice_ != 0.0) {
    out.push_back(proto::toJson(proto::SliceScroll{.target = messageTarget(),
                                                   .delta = std::clamp(pendingSlice_, -1.0, 1.0)}));
  }
  if (cameraDirty_ && camera_) {
    const ViewCameraState& c = *camera_;
    const double m = 1e5;  // the protocol's coordinate range
    const auto inRange = [&](const glm::dvec3& v) { return glm::clamp(v, -m, m); };
    out.push_back(proto::toJson(
        proto::CameraSet{.view = cameraView_,
                         .projection = c.orthographic ? "orthographic" : "perspective",
                         .eye = inRange(c.eye),
                         .target = inRange(c.target),
                         .up = c.up,
                         .fovYDeg = std::clamp(c.fovYDeg, 1.0, 170.0),
                         .orthoHeightMm = std::clamp(c.orthoHeightMm, 1e-3, m)}));
    sentCameras_.push_back(c);
    if (sentCameras_.size() > 8) sentCameras_.pop_front();
    cameraDirty_ = false;
  }
  pendingTranslate_ = glm::dvec3(0.0);
  pendingRotate_ = glm::dvec3(0.0);
  pendingSlice_ = 0.0;
  return out;
}

std::vector<std::string> keyMapLines() {
  return {
      "left drag           move the lens in the view plane",
      "shift + left drag   tilt the lens (about the screen axes)",
      "ctrl + left drag    twist the lens about its axis",
      "wheel               move the lens in depth (along its axis)",
      "up / down, pg up/dn scroll the focus slice",
      "m / shift+m         next / previous focus mode",
      "n / shift+n         next / previous context mode",
      "p / shift+p         next / previous preset",
      "s  z  y  shift+x    sculpt: save pose, undo, redo, clear",
      "o / shift+o         reveal the carved region / carve it again (shift: next mode)",
      "t / space           trace on-off / pause",
      "[ ]  - =            trace span -/+ 0.5 s, w_user -/+ 0.1 (shift: 0.01)",
      "{ }                 slice history span -/+ 0.5 s (the sub-volume from history)",
      "d / g               trace distance falloff on-off / chromadepth on-off",
      "keypad 9 3 / 8 2    sub-volume front / back plane nearer, farther",
      ", / .               lens 10 % smaller / larger (shift: depth only)",
      "b / shift+b         next / previous lens shape (box, cylinder, sphere)",
      "v / shift+v, tab    next / previous view",
      "1..9 / 0            act on another user's lens / on mine",
      "c / shift+c         take / release control of that lens",
      "l / shift+l         lock it to depth only / unlock",
      "k / shift+k         copy my lens onto that lens (shift: with my focus rendering)",
      "right drag          turn the view about its target (ctrl: pan, shift: zoom)",
      "ctrl + arrows       turn the view (ctrl+shift+up/down: zoom), r: reset it",
      "f12                 save the view as PNG with a caption (--stills DIR)",
      "f9                  store the view in the patient's study in the PACS",
      "h  f1  esc          hud on-off, this key map, quit",
  };
}

}  // namespace lensroom::client
