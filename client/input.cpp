#include "client/input.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

namespace lensroom::client {
namespace {

using nlohmann::json;

json vec(const glm::dvec3& v) { return json::array({v.x, v.y, v.z}); }

double clampAbs(double v, double m) { return std::clamp(v, -m, m); }

}  // namespace

std::string cycle(const std::vector<std::string>& list, const std::string& current, int step) {
  if (list.empty()) return "";
  const auto it = std::find(list.begin(), list.end(), current);
  if (it == list.end()) return list.front();
  const long n = static_cast<long>(list.size());
  const long i = ((it - list.begin()) + step % n + n) % n;
  return list[static_cast<std::size_t>(i)];
}

void InputMapper::withTarget(json& j) const {
  if (!target_.empty()) j["target"] = target_;
}

InputResult InputMapper::key(int key, int mods, const InputContext& ctx) {
  InputResult r;
  const bool shift = (mods & kModShift) != 0;
  auto msg = [&](json j, bool targeted = true) {
    if (targeted) withTarget(j);
    r.messages.push_back(std::move(j));
  };
  switch (key) {
    case GLFW_KEY_F1: r.ui = UiAction::ToggleKeyMap; break;
    case GLFW_KEY_H: r.ui = UiAction::ToggleHud; break;
    case GLFW_KEY_ESCAPE: r.ui = UiAction::Quit; break;
    case GLFW_KEY_UP:
    case GLFW_KEY_PAGE_UP: pendingSlice_ -= tuning_.sliceStep; break;  // towards the lens's front
    case GLFW_KEY_DOWN:
    case GLFW_KEY_PAGE_DOWN: pendingSlice_ += tuning_.sliceStep; break;
    case GLFW_KEY_M:
      msg({{"type", "set_assignment"}, {"region", "focus"},
           {"mode", cycle({"volume", "slice", "subvolume", "hidden"}, ctx.focusMode, shift ? -1 : 1)}});
      break;
    case GLFW_KEY_N:
      msg({{"type", "set_assignment"}, {"region", "context"},
           {"mode", cycle({"volume", "slice", "subvolume", "hidden"}, ctx.contextMode, shift ? -1 : 1)}});
      break;
    case GLFW_KEY_P:
      if (!ctx.presets.empty()) {
        presetIndex_ = presetIndex_ < 0 ? (shift ? static_cast<int>(ctx.presets.size()) - 1 : 0)
                                        : presetIndex_ + (shift ? -1 : 1);
        const int n = static_cast<int>(ctx.presets.size());
        presetIndex_ = ((presetIndex_ % n) + n) % n;
        msg({{"type", "set_preset"}, {"name", ctx.presets[static_cast<std::size_t>(presetIndex_)]}});
      }
      break;
    case GLFW_KEY_S: msg({{"type", "sculpt"}, {"action", "save"}}, false); break;
    case GLFW_KEY_Z: msg({{"type", "sculpt"}, {"action", "undo"}}, false); break;
    case GLFW_KEY_Y: msg({{"type", "sculpt"}, {"action", "redo"}}, false); break;
    case GLFW_KEY_X:
      if (shift) msg({{"type", "sculpt"}, {"action", "clear"}}, false);  // Shift: no accidental clears
      break;
    case GLFW_KEY_T: msg({{"type", "trace"}, {"enabled", !ctx.traceEnabled}}); break;
    case GLFW_KEY_SPACE: msg({{"type", "trace"}, {"paused", !ctx.tracePaused}}); break;
    case GLFW_KEY_LEFT_BRACKET:
      msg({{"type", "trace"}, {"span_s", std::clamp(ctx.traceSpanS - tuning_.spanStepS, 0.0, 3600.0)}});
      break;
    case GLFW_KEY_RIGHT_BRACKET:
      msg({{"type", "trace"}, {"span_s", std::clamp(ctx.traceSpanS + tuning_.spanStepS, 0.0, 3600.0)}});
      break;
    case GLFW_KEY_MINUS:
      msg({{"type", "trace"}, {"w_user", std::clamp(ctx.traceWUser - tuning_.wUserStep, 0.0, 1.0)}});
      break;
    case GLFW_KEY_EQUAL:
      msg({{"type", "trace"}, {"w_user", std::clamp(ctx.traceWUser + tuning_.wUserStep, 0.0, 1.0)}});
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
        msg({{"type", shift ? "release_control" : "take_control"}, {"target", target_}}, false);
      }
      break;
    case GLFW_KEY_L:
      if (!target_.empty()) {
        msg({{"type", "lock"}, {"target", target_}, {"depth_only", !shift}}, false);
      }
      break;
    case GLFW_KEY_0: target_.clear(); break;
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

void InputMapper::setViewIndex(int index) { viewIndex_ = index; }

void InputMapper::mouseButton(int button, bool pressed, int /*mods*/) {
  if (button != GLFW_MOUSE_BUTTON_LEFT) return;
  leftDown_ = pressed;
  if (!pressed) lastCursor_.reset();
}

void InputMapper::mouseMove(double x, double y, int mods, const InputContext& ctx) {
  const glm::dvec2 p(x, y);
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
    json j = {{"type", "lens_nudge"}};
    // The protocol's per-message ranges; a frame's worth of motion never comes near them.
    const glm::dvec3 t(clampAbs(pendingTranslate_.x, 1000.0), clampAbs(pendingTranslate_.y, 1000.0),
                       clampAbs(pendingTranslate_.z, 1000.0));
    const double pi = std::numbers::pi;
    const glm::dvec3 r(clampAbs(pendingRotate_.x, pi), clampAbs(pendingRotate_.y, pi), clampAbs(pendingRotate_.z, pi));
    if (moved) j["translate_mm"] = vec(t);
    if (turned) j["rotate_rad"] = vec(r);
    withTarget(j);
    out.push_back(std::move(j));
  }
  if (pendingSlice_ != 0.0) {
    json j = {{"type", "slice_scroll"}, {"delta", std::clamp(pendingSlice_, -1.0, 1.0)}};
    withTarget(j);
    out.push_back(std::move(j));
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
      "t / space           trace on-off / pause",
      "[ ]  - =            trace span -/+ 0.5 s, w_user -/+ 0.1",
      "v / shift+v, tab    next / previous view",
      "1..9 / 0            act on another user's lens / on mine",
      "c / shift+c         take / release control of that lens",
      "l / shift+l         lock it to depth only / unlock",
      "h  f1  esc          hud on-off, this key map, quit",
  };
}

}  // namespace lensroom::client
