// The input layer as a pure mapping: synthetic events in, protocol messages out.
#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <regex>

#include <GLFW/glfw3.h>
#include <gtest/gtest.h>

#include "client/input.h"
#include "protocol/messages.h"
#include "tests/support/test_support.h"

namespace lensroom::client {
namespace {

using nlohmann::json;

InputContext ctx() {
  InputContext c;
  c.selfId = "rad";
  c.role = "radiologist";
  c.userIds = {"rad", "sur"};
  c.presets = {"volume-context", "focus-context", "subvolume"};
  c.viewNames = {"self", "birdseye", "sur"};
  c.cameraRight = {1, 0, 0};
  c.cameraUp = {0, 0, 1};
  c.mmPerPixel = 0.5;
  return c;
}

// Every message the mapper emits must be valid protocol v1 (the server's own parser says so).
void expectValid(const json& j) {
  const auto r = protocol::parseClientMessage(j.dump());
  EXPECT_TRUE(r.message) << j.dump() << ": " << r.error.message;
}

TEST(ClientInput, LeftDragMovesTheLensInTheViewPlaneAtMostOncePerFlush) {
  InputMapper m;
  const InputContext c = ctx();
  m.mouseMove(100, 100, 0, c);
  EXPECT_TRUE(m.flush().empty()) << "a move without a button does nothing";
  m.mouseButton(GLFW_MOUSE_BUTTON_LEFT, true, 0);
  m.mouseMove(100, 100, 0, c);
  for (int i = 1; i <= 10; ++i) m.mouseMove(100 + i, 100 - i, 0, c);  // 10 px right, 10 px up
  const auto out = m.flush();
  ASSERT_EQ(out.size(), 1u) << "ten moves coalesce into one nudge";
  EXPECT_EQ(out[0]["type"], "lens_nudge");
  // Identity lens: lens x = world x (screen right), lens y = world y, lens z = world z (screen up).
  const auto t = out[0]["translate_mm"];
  EXPECT_DOUBLE_EQ(t[0].get<double>(), 5.0);  // 10 px * 0.5 mm
  EXPECT_DOUBLE_EQ(t[1].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(t[2].get<double>(), 5.0);
  EXPECT_FALSE(out[0].contains("rotate_rad"));
  expectValid(out[0]);
  EXPECT_TRUE(m.flush().empty()) << "nothing moved since";
}

TEST(ClientInput, ViewPlaneMoveIsExpressedInTheLensFrame) {
  InputMapper m;
  InputContext c = ctx();
  // The lens turned 90 degrees about world z: its x axis points along world y.
  c.lensOrientation = glm::angleAxis(std::acos(0.0), glm::dvec3(0, 0, 1));
  m.mouseButton(GLFW_MOUSE_BUTTON_LEFT, true, 0);
  m.mouseMove(0, 0, 0, c);
  m.mouseMove(4, 0, 0, c);  // 2 mm along world x (screen right)
  const auto out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  const auto t = out[0]["translate_mm"];
  // World +x is the lens's -y after that turn. 1e-12: the rounding of cos(pi/2).
  EXPECT_NEAR(t[0].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(t[1].get<double>(), -2.0, 1e-12);
  EXPECT_NEAR(t[2].get<double>(), 0.0, 1e-12);
}

TEST(ClientInput, ModifiersRotateAndTheWheelMovesInDepth) {
  InputMapper m;
  const InputContext c = ctx();
  m.mouseButton(GLFW_MOUSE_BUTTON_LEFT, true, 0);
  m.mouseMove(0, 0, kModControl, c);
  m.mouseMove(10, 0, kModControl, c);
  auto out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].contains("translate_mm"));
  EXPECT_DOUBLE_EQ(out[0]["rotate_rad"][2].get<double>(), 10 * m.tuning().radPerPixel);  // twist
  m.mouseMove(10, 5, kModShift, c);  // tilt about the screen's right axis (world x)
  out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_DOUBLE_EQ(out[0]["rotate_rad"][0].get<double>(), 5 * m.tuning().radPerPixel);
  expectValid(out[0]);
  m.mouseButton(GLFW_MOUSE_BUTTON_LEFT, false, 0);
  m.scroll(2, c);
  m.scroll(1, c);
  out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_DOUBLE_EQ(out[0]["translate_mm"][2].get<double>(), 3 * m.tuning().wheelMmPerStep);
}

TEST(ClientInput, KeysScrollTheSliceAndCycleModesAndPresets) {
  InputMapper m;
  InputContext c = ctx();
  EXPECT_TRUE(m.key(GLFW_KEY_DOWN, 0, c).messages.empty()) << "slice scrolls are continuous";
  m.key(GLFW_KEY_DOWN, 0, c);
  m.key(GLFW_KEY_UP, 0, c);
  auto out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0]["type"], "slice_scroll");
  EXPECT_NEAR(out[0]["delta"].get<double>(), m.tuning().sliceStep, 1e-15);  // 2 down - 1 up
  expectValid(out[0]);

  c.focusMode = "slice";
  auto r = m.key(GLFW_KEY_M, 0, c);
  ASSERT_EQ(r.messages.size(), 1u);
  EXPECT_EQ(r.messages[0]["mode"], "subvolume");
  EXPECT_EQ(r.messages[0]["region"], "focus");
  r = m.key(GLFW_KEY_M, kModShift, c);
  EXPECT_EQ(r.messages[0]["mode"], "volume");
  c.focusMode = "hidden";
  EXPECT_EQ(m.key(GLFW_KEY_M, 0, c).messages[0]["mode"], "volume") << "wraps";
  expectValid(r.messages[0]);

  EXPECT_EQ(m.key(GLFW_KEY_P, 0, c).messages[0]["name"], "volume-context");
  EXPECT_EQ(m.key(GLFW_KEY_P, 0, c).messages[0]["name"], "focus-context");
  EXPECT_EQ(m.key(GLFW_KEY_P, kModShift, c).messages[0]["name"], "volume-context");
  EXPECT_EQ(m.key(GLFW_KEY_P, kModShift, c).messages[0]["name"], "subvolume");
}

TEST(ClientInput, SculptTraceAndControlKeys) {
  InputMapper m;
  InputContext c = ctx();
  EXPECT_EQ(m.key(GLFW_KEY_S, 0, c).messages[0]["action"], "save");
  EXPECT_EQ(m.key(GLFW_KEY_Z, 0, c).messages[0]["action"], "undo");
  EXPECT_EQ(m.key(GLFW_KEY_Y, 0, c).messages[0]["action"], "redo");
  EXPECT_TRUE(m.key(GLFW_KEY_X, 0, c).messages.empty()) << "clear needs Shift";
  EXPECT_EQ(m.key(GLFW_KEY_X, kModShift, c).messages[0]["action"], "clear");
  // O reveals what was carved (the sculpted region as a volume), and carves it again.
  c.sculptMode = "hidden";
  const json reveal = m.key(GLFW_KEY_O, 0, c).messages.at(0);
  EXPECT_EQ(reveal["type"], "set_assignment");
  EXPECT_EQ(reveal["region"], "sculpt");
  EXPECT_EQ(reveal["mode"], "volume");
  expectValid(reveal);
  c.sculptMode = "slice";
  EXPECT_EQ(m.key(GLFW_KEY_O, 0, c).messages.at(0)["mode"], "hidden");
  EXPECT_EQ(m.key(GLFW_KEY_O, kModShift, c).messages.at(0)["mode"], "subvolume")
      << "Shift: the next mode";

  c.traceEnabled = true;
  EXPECT_EQ(m.key(GLFW_KEY_T, 0, c).messages[0]["enabled"], false);
  c.tracePaused = false;
  EXPECT_EQ(m.key(GLFW_KEY_SPACE, 0, c).messages[0]["paused"], true);
  c.traceSpanS = 0.2;
  EXPECT_DOUBLE_EQ(m.key(GLFW_KEY_LEFT_BRACKET, 0, c).messages[0]["span_s"].get<double>(), 0.0)
      << "clamped at 0";
  EXPECT_DOUBLE_EQ(m.key(GLFW_KEY_RIGHT_BRACKET, 0, c).messages[0]["span_s"].get<double>(), 0.7);
  // With Shift ({ and }): the slice history's span, not the trace's.
  c.sliceSpanS = 2.0;
  const json slice = m.key(GLFW_KEY_RIGHT_BRACKET, kModShift, c).messages.at(0);
  EXPECT_EQ(slice["type"], "slice_history");
  EXPECT_DOUBLE_EQ(slice["span_s"].get<double>(), 2.5);
  expectValid(slice);
  c.sliceSpanS = 0.3;
  EXPECT_DOUBLE_EQ(
      m.key(GLFW_KEY_LEFT_BRACKET, kModShift, c).messages.at(0)["span_s"].get<double>(), 0.0)
      << "clamped at 0";
  c.traceWUser = 0.95;
  EXPECT_DOUBLE_EQ(m.key(GLFW_KEY_EQUAL, 0, c).messages[0]["w_user"].get<double>(), 1.0)
      << "clamped at 1";
  expectValid(m.key(GLFW_KEY_MINUS, 0, c).messages[0]);

  // No target: control keys do nothing; 1 picks the first other user.
  EXPECT_TRUE(m.key(GLFW_KEY_C, 0, c).messages.empty());
  m.key(GLFW_KEY_1, 0, c);
  EXPECT_EQ(m.target(), "sur");
  auto take = m.key(GLFW_KEY_C, 0, c).messages;
  ASSERT_EQ(take.size(), 1u);
  EXPECT_EQ(take[0]["type"], "take_control");
  EXPECT_EQ(take[0]["target"], "sur");
  EXPECT_EQ(m.key(GLFW_KEY_L, 0, c).messages[0]["depth_only"], true);
  EXPECT_EQ(m.key(GLFW_KEY_C, kModShift, c).messages[0]["type"], "release_control");
  // Lens input now goes to the target.
  m.scroll(1, c);
  EXPECT_EQ(m.flush()[0]["target"], "sur");
  EXPECT_EQ(m.key(GLFW_KEY_M, 0, c).messages[0]["target"], "sur");
  m.key(GLFW_KEY_2, 0, c);
  EXPECT_EQ(m.target(), "sur") << "no second other user: unchanged";
  m.key(GLFW_KEY_0, 0, c);
  EXPECT_EQ(m.target(), "");
  m.scroll(1, c);
  EXPECT_FALSE(m.flush()[0].contains("target"));
}

TEST(ClientInput, LensSizeShapeAndCopyKeys) {
  InputMapper m;
  InputContext c = ctx();
  c.lensShape = "cylinder";
  c.lensSizeMm = {20, 20, 40};
  auto larger = m.key(GLFW_KEY_PERIOD, 0, c).messages;
  ASSERT_EQ(larger.size(), 1u);
  expectValid(larger[0]);
  EXPECT_EQ(larger[0]["type"], "lens_shape");
  EXPECT_DOUBLE_EQ(larger[0]["size_mm"][0].get<double>(), 22.0);
  EXPECT_DOUBLE_EQ(larger[0]["size_mm"][2].get<double>(), 44.0);
  const auto deeper = m.key(GLFW_KEY_COMMA, kModShift, c).messages[0];
  EXPECT_DOUBLE_EQ(deeper["size_mm"][0].get<double>(), 20.0) << "shift: depth only";
  EXPECT_DOUBLE_EQ(deeper["size_mm"][2].get<double>(), 36.0);
  EXPECT_EQ(m.key(GLFW_KEY_B, 0, c).messages[0]["shape"], "sphere");
  EXPECT_EQ(m.key(GLFW_KEY_B, kModShift, c).messages[0]["shape"], "box");
  c.lensSizeMm = {0.1, 0.1, 0.1};
  expectValid(m.key(GLFW_KEY_COMMA, 0, c).messages[0]);  // never below the protocol's 0.1 mm
  // Copy needs another user's lens to act on.
  EXPECT_TRUE(m.key(GLFW_KEY_K, 0, c).messages.empty());
  m.key(GLFW_KEY_1, 0, c);
  const auto copy = m.key(GLFW_KEY_K, kModShift, c).messages;
  ASSERT_EQ(copy.size(), 1u);
  expectValid(copy[0]);
  EXPECT_EQ(copy[0]["type"], "copy_lens");
  EXPECT_EQ(copy[0]["target"], "sur");
  EXPECT_EQ(copy[0]["assignment"], true);
  EXPECT_EQ(m.key(GLFW_KEY_PERIOD, 0, c).messages[0]["target"], "sur");
}

glm::dvec3 v3(const json& a) {
  return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()};
}

// Right drag orbits the shown view's camera about its target, Ctrl + right drag pans it, Shift +
// right drag zooms; Ctrl + arrows and Ctrl + Shift + up / down do the same from the keyboard;
// R resets the view. One camera message per flush, for the view shown.
TEST(ClientInput, RightDragAndCtrlArrowsTurnPanAndZoomTheView) {
  InputMapper m;
  InputContext c = ctx();
  c.cameraView = "birdseye";
  c.camera.eye = {0, -300, 0};
  c.camera.target = {10, 0, 5};
  c.camera.up = {0, 0, 1};
  c.initialCamera = c.camera;
  const double dist = glm::length(c.camera.eye - c.camera.target);
  m.mouseButton(GLFW_MOUSE_BUTTON_RIGHT, true, 0);
  m.mouseMove(100, 100, 0, c);
  m.mouseMove(160, 100, 0, c);
  auto out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  expectValid(out[0]);
  EXPECT_EQ(out[0]["type"], "camera");
  EXPECT_EQ(out[0]["view"], "birdseye");
  const glm::dvec3 eye = v3(out[0]["eye"]), target = v3(out[0]["target"]);
  EXPECT_EQ(target, c.camera.target) << "an orbit keeps the target";
  EXPECT_NEAR(glm::length(eye - target), dist, 1e-9) << "and the distance";
  EXPECT_GT(glm::length(eye - c.camera.eye), 1.0);
  EXPECT_NEAR(eye.z, c.camera.eye.z, 1e-9) << "a horizontal drag turns about the up axis";
  // The state has not caught up yet: the next drag goes on from the camera this client sent.
  m.mouseMove(220, 100, 0, c);
  const glm::dvec3 eye2 = v3(m.flush()[0]["eye"]);
  EXPECT_GT(glm::length(eye2 - c.camera.eye), glm::length(eye - c.camera.eye));
  // Ctrl: pan; both eye and target move, by the view's mm per pixel.
  m.mouseMove(230, 100, kModControl, c);
  const auto pan = m.flush()[0];
  EXPECT_NEAR(glm::length(v3(pan["target"]) - c.camera.target), 10 * c.mmPerPixel, 1e-9);
  // Shift: zoom; a drag up comes closer.
  m.mouseMove(230, 50, kModShift, c);
  const auto closer = m.flush()[0];
  EXPECT_LT(glm::length(v3(closer["eye"]) - v3(closer["target"])), dist);
  m.mouseButton(GLFW_MOUSE_BUTTON_RIGHT, false, 0);
  EXPECT_TRUE(m.flush().empty()) << "nothing moved";
  // Someone else moved the camera: the next turn starts from theirs.
  c.camera.eye = {300, 0, 0};
  EXPECT_TRUE(m.key(GLFW_KEY_LEFT, kModControl, c).messages.empty()) << "a continuous input";
  const auto turned = m.flush()[0];
  EXPECT_NEAR(glm::length(v3(turned["eye"]) - glm::dvec3(300, 0, 0)), 0.05 * 290.17, 1.0);
  // R: back to the camera this client first saw.
  m.key(GLFW_KEY_R, 0, c);
  const auto reset = m.flush()[0];
  EXPECT_EQ(v3(reset["eye"]), glm::dvec3(0, -300, 0));
  // An orthographic view zooms by its height.
  c.camera.orthographic = true;
  c.camera.orthoHeightMm = 200;
  c.cameraView = "self";
  m.key(GLFW_KEY_UP, kModControl | kModShift, c);
  const auto ortho = m.flush()[0];
  expectValid(ortho);
  EXPECT_EQ(ortho["view"], "self");
  EXPECT_DOUBLE_EQ(ortho["ortho_height_mm"].get<double>(), 180.0);
  // Up / down without Ctrl still scroll the slice.
  EXPECT_TRUE(m.key(GLFW_KEY_UP, 0, c).messages.empty());
  EXPECT_EQ(m.flush()[0]["type"], "slice_scroll");
}

// The studies' conditions from the keyboard: chromadepth, the trace's distance falloff, w_user
// to two decimals (Tr1 0.35, Tr2 0.05), and the sub-volume's front and back planes on their own
// (FCP, FBCP).
TEST(ClientInput, StudyConditionKeys) {
  InputMapper m;
  InputContext c = ctx();
  c.focusChromadepth = false;
  const auto g = m.key(GLFW_KEY_G, 0, c).messages[0];
  expectValid(g);
  EXPECT_EQ(g["region"], "focus");
  EXPECT_EQ(g["chromadepth"], true);
  c.traceDistanceWeight = true;
  EXPECT_EQ(m.key(GLFW_KEY_D, 0, c).messages[0]["distance_weight"], false);
  c.traceWUser = 0.4;
  const auto fine = m.key(GLFW_KEY_MINUS, kModShift, c).messages[0];
  expectValid(fine);
  EXPECT_NEAR(fine["w_user"].get<double>(), 0.39, 1e-12);
  c.focusSubvolume = {0.2, 0.6};
  const auto back = m.key(GLFW_KEY_KP_2, 0, c).messages[0];
  expectValid(back);
  EXPECT_NEAR(back["subvolume"][0].get<double>(), 0.2, 1e-12) << "the front plane stays";
  EXPECT_NEAR(back["subvolume"][1].get<double>(), 0.65, 1e-12);
  EXPECT_EQ(back["subvolume_from_history"], false);
  const auto front = m.key(GLFW_KEY_KP_9, 0, c).messages[0];
  EXPECT_NEAR(front["subvolume"][0].get<double>(), 0.15, 1e-12);
  EXPECT_NEAR(front["subvolume"][1].get<double>(), 0.6, 1e-12) << "the back plane stays";
  c.focusSubvolume = {0.5, 0.5};
  const auto past = m.key(GLFW_KEY_KP_3, 0, c).messages[0];
  EXPECT_NEAR(past["subvolume"][0].get<double>(), 0.5, 1e-12) << "never behind the back plane";
}

TEST(ClientInput, ViewSwitchAndUiKeys) {
  InputMapper m;
  const InputContext c = ctx();
  EXPECT_EQ(m.key(GLFW_KEY_V, 0, c).switchView, "birdseye");
  EXPECT_EQ(m.key(GLFW_KEY_V, 0, c).switchView, "sur");
  EXPECT_EQ(m.key(GLFW_KEY_V, 0, c).switchView, "self");
  EXPECT_EQ(m.key(GLFW_KEY_V, kModShift, c).switchView, "sur");
  EXPECT_EQ(m.key(GLFW_KEY_F1, 0, c).ui, UiAction::ToggleKeyMap);
  EXPECT_EQ(m.key(GLFW_KEY_H, 0, c).ui, UiAction::ToggleHud);
  EXPECT_EQ(m.key(GLFW_KEY_ESCAPE, 0, c).ui, UiAction::Quit);
  const InputResult still = m.key(GLFW_KEY_F12, 0, c);
  EXPECT_EQ(still.ui, UiAction::SaveStill);
  EXPECT_TRUE(still.messages.empty()) << "a still is saved locally; nothing goes to the server";
}

TEST(ClientInput, HugeDragsStayInsideTheProtocolRanges) {
  InputMapper m;
  InputContext c = ctx();
  c.mmPerPixel = 100.0;
  m.mouseButton(GLFW_MOUSE_BUTTON_LEFT, true, 0);
  m.mouseMove(0, 0, 0, c);
  m.mouseMove(1e6, 0, 0, c);
  m.mouseMove(1e6, 0, kModControl, c);
  m.mouseMove(2e6, 0, kModControl, c);
  const auto out = m.flush();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_DOUBLE_EQ(out[0]["translate_mm"][0].get<double>(), 1000.0);
  expectValid(out[0]);
}

TEST(ClientInput, CycleAndKeyMap) {
  EXPECT_EQ(cycle({"a", "b", "c"}, "c", 1), "a");
  EXPECT_EQ(cycle({"a", "b", "c"}, "a", -1), "c");
  EXPECT_EQ(cycle({"a", "b"}, "zzz", 1), "a");
  EXPECT_EQ(cycle({}, "a", 1), "");
  EXPECT_GE(keyMapLines().size(), 10u);
}

// ---- The shared case table (tests/web/input_cases.json), which web/input.js runs as well. ----

// GLFW's key names without GLFW_KEY_ (the table's), as key codes; -1 for a name not known here.
int keyOf(const std::string& name) {
  static const std::map<std::string, int> named = {
      {"SPACE", GLFW_KEY_SPACE},
      {"TAB", GLFW_KEY_TAB},
      {"ESCAPE", GLFW_KEY_ESCAPE},
      {"ENTER", GLFW_KEY_ENTER},
      {"BACKSPACE", GLFW_KEY_BACKSPACE},
      {"INSERT", GLFW_KEY_INSERT},
      {"DELETE", GLFW_KEY_DELETE},
      {"HOME", GLFW_KEY_HOME},
      {"END", GLFW_KEY_END},
      {"UP", GLFW_KEY_UP},
      {"DOWN", GLFW_KEY_DOWN},
      {"LEFT", GLFW_KEY_LEFT},
      {"RIGHT", GLFW_KEY_RIGHT},
      {"PAGE_UP", GLFW_KEY_PAGE_UP},
      {"PAGE_DOWN", GLFW_KEY_PAGE_DOWN},
      {"LEFT_BRACKET", GLFW_KEY_LEFT_BRACKET},
      {"RIGHT_BRACKET", GLFW_KEY_RIGHT_BRACKET},
      {"MINUS", GLFW_KEY_MINUS},
      {"EQUAL", GLFW_KEY_EQUAL},
      {"COMMA", GLFW_KEY_COMMA},
      {"PERIOD", GLFW_KEY_PERIOD},
      {"SLASH", GLFW_KEY_SLASH},
      {"BACKSLASH", GLFW_KEY_BACKSLASH},
      {"SEMICOLON", GLFW_KEY_SEMICOLON},
      {"APOSTROPHE", GLFW_KEY_APOSTROPHE},
      {"GRAVE_ACCENT", GLFW_KEY_GRAVE_ACCENT},
  };
  if (const auto it = named.find(name); it != named.end()) return it->second;
  std::smatch m;
  if (name.size() == 1 && name[0] >= 'A' && name[0] <= 'Z') return GLFW_KEY_A + (name[0] - 'A');
  if (name.size() == 1 && name[0] >= '0' && name[0] <= '9') return GLFW_KEY_0 + (name[0] - '0');
  static const std::regex kp("KP_([0-9])"), f("F([1-9]|1[0-9]|2[0-5])");
  if (std::regex_match(name, m, kp)) return GLFW_KEY_KP_0 + std::stoi(m[1]);
  if (std::regex_match(name, m, f)) return GLFW_KEY_F1 + std::stoi(m[1]) - 1;
  return -1;
}

const char* uiName(UiAction a) {
  switch (a) {
    case UiAction::None:
      return "none";
    case UiAction::ToggleKeyMap:
      return "toggleKeyMap";
    case UiAction::ToggleHud:
      return "toggleHud";
    case UiAction::SaveStill:
      return "saveStill";
    case UiAction::StoreView:
      return "storeView";
    case UiAction::Quit:
      return "quit";
  }
  return "?";
}

glm::dvec3 vec3Of(const json& j) {
  if (!j.is_array() || j.size() != 3) throw std::runtime_error("not [x, y, z]: " + j.dump());
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

std::vector<std::string> stringsOf(const json& j) {
  return j.get<std::vector<std::string>>();
}

// A partial camera over the default one (unknown members throw).
ViewCameraState cameraOf(const json& j) {
  ViewCameraState c;
  for (const auto& [k, v] : j.items()) {
    if (k == "orthographic") {
      c.orthographic = v.get<bool>();
    } else if (k == "eye") {
      c.eye = vec3Of(v);
    } else if (k == "target") {
      c.target = vec3Of(v);
    } else if (k == "up") {
      c.up = vec3Of(v);
    } else if (k == "fovYDeg") {
      c.fovYDeg = v.get<double>();
    } else if (k == "orthoHeightMm") {
      c.orthoHeightMm = v.get<double>();
    } else {
      throw std::runtime_error("unknown camera member " + k);
    }
  }
  return c;
}

// A case's partial context over InputContext's defaults, its members named as web/input.js's
// emptyContext() names them (unknown members throw: a misspelt one would test nothing).
InputContext contextOf(const json& j) {
  InputContext c;
  for (const auto& [k, v] : j.items()) {
    if (k == "selfId") {
      c.selfId = v.get<std::string>();
    } else if (k == "role") {
      c.role = v.get<std::string>();
    } else if (k == "userIds") {
      c.userIds = stringsOf(v);
    } else if (k == "presets") {
      c.presets = stringsOf(v);
    } else if (k == "viewNames") {
      c.viewNames = stringsOf(v);
    } else if (k == "lensOrientation") {
      if (!v.is_array() || v.size() != 4) throw std::runtime_error("not [w, x, y, z]");
      c.lensOrientation = glm::dquat(v[0].get<double>(), v[1].get<double>(), v[2].get<double>(),
                                     v[3].get<double>());
    } else if (k == "cameraRight") {
      c.cameraRight = vec3Of(v);
    } else if (k == "cameraUp") {
      c.cameraUp = vec3Of(v);
    } else if (k == "mmPerPixel") {
      c.mmPerPixel = v.get<double>();
    } else if (k == "camera") {
      c.camera = cameraOf(v);
    } else if (k == "cameraView") {
      c.cameraView = v.get<std::string>();
    } else if (k == "initialCamera") {
      if (v.is_null()) {
        c.initialCamera.reset();
      } else {
        c.initialCamera = cameraOf(v);
      }
    } else if (k == "lensShape") {
      c.lensShape = v.get<std::string>();
    } else if (k == "lensSizeMm") {
      c.lensSizeMm = vec3Of(v);
    } else if (k == "focusMode") {
      c.focusMode = v.get<std::string>();
    } else if (k == "contextMode") {
      c.contextMode = v.get<std::string>();
    } else if (k == "sculptMode") {
      c.sculptMode = v.get<std::string>();
    } else if (k == "focusChromadepth") {
      c.focusChromadepth = v.get<bool>();
    } else if (k == "focusSubvolume") {
      if (!v.is_array() || v.size() != 2) throw std::runtime_error("not [front, back]");
      c.focusSubvolume = {v[0].get<double>(), v[1].get<double>()};
    } else if (k == "traceEnabled") {
      c.traceEnabled = v.get<bool>();
    } else if (k == "tracePaused") {
      c.tracePaused = v.get<bool>();
    } else if (k == "traceDistanceWeight") {
      c.traceDistanceWeight = v.get<bool>();
    } else if (k == "traceSpanS") {
      c.traceSpanS = v.get<double>();
    } else if (k == "traceWUser") {
      c.traceWUser = v.get<double>();
    } else if (k == "sliceSpanS") {
      c.sliceSpanS = v.get<double>();
    } else if (k == "controlsTarget") {
      c.controlsTarget = v.get<bool>();
    } else {
      throw std::runtime_error("unknown context member " + k);
    }
  }
  return c;
}

// The first difference of `got` from `want` as "path: what", or nothing when they agree: objects
// by members in any order, arrays in order, numbers within 1e-9 (relative above 1).
std::optional<std::string> difference(const json& want, const json& got, const std::string& path) {
  const std::string at = path.empty() ? "/" : path;
  if (want.is_number()) {
    if (!got.is_number()) return at + ": expected " + want.dump() + ", got " + got.dump();
    const double a = want.get<double>(), b = got.get<double>();
    if (std::fabs(a - b) <= 1e-9 * std::max({1.0, std::fabs(a), std::fabs(b)})) return std::nullopt;
    return at + ": expected " + want.dump() + ", got " + got.dump();
  }
  if (want.is_array()) {
    if (!got.is_array() || got.size() != want.size())
      return at + ": expected " + want.dump() + ", got " + got.dump();
    for (std::size_t i = 0; i < want.size(); ++i) {
      if (auto d = difference(want[i], got[i], path + "/" + std::to_string(i))) return d;
    }
    return std::nullopt;
  }
  if (want.is_object()) {
    if (!got.is_object()) return at + ": expected an object, got " + got.dump();
    for (const auto& [k, v] : want.items()) {
      if (!got.contains(k)) return path + "/" + k + ": missing";
    }
    for (const auto& [k, v] : got.items()) {
      if (!want.contains(k)) return path + "/" + k + ": not expected (" + v.dump() + ")";
    }
    for (const auto& [k, v] : want.items()) {
      if (auto d = difference(v, got[k], path + "/" + k)) return d;
    }
    return std::nullopt;
  }
  if (want == got) return std::nullopt;
  return at + ": expected " + want.dump() + ", got " + got.dump();
}

// One case: nothing when it maps as listed, else what differed.
std::optional<std::string> runCase(const json& c) {
  const InputContext ctx = contextOf(c.value("context", json::object()));
  InputMapper m;
  std::vector<json> got;
  UiAction ui = UiAction::None;
  std::optional<std::string> switchView;
  for (const json& e : c.at("events")) {
    const int mods = e.value("mods", 0);
    if (e.contains("key")) {
      const int key = keyOf(e["key"].get<std::string>());
      if (key < 0) return "unknown key name " + e["key"].dump();
      InputResult r = m.key(key, mods, ctx);
      got.insert(got.end(), r.messages.begin(), r.messages.end());
      if (r.ui != UiAction::None) ui = r.ui;
      if (r.switchView) switchView = r.switchView;
    } else if (e.contains("button")) {
      m.mouseButton(e["button"].get<int>(), e.at("pressed").get<bool>(), mods);
    } else if (e.contains("move")) {
      m.mouseMove(e["move"].at(0).get<double>(), e["move"].at(1).get<double>(), mods, ctx);
    } else if (e.contains("scroll")) {
      m.scroll(e["scroll"].get<double>(), ctx);
    } else if (e.contains("flush")) {
      for (auto& j : m.flush()) got.push_back(std::move(j));
    } else {
      return "unknown event " + e.dump();
    }
  }
  // Whatever the table says, every message the mapper sends is valid protocol v1.
  for (const json& j : got) {
    const auto parsed = protocol::parseClientMessage(j.dump());
    if (!parsed.message) return "sent an invalid message " + j.dump() + ": " + parsed.error.message;
  }
  const json& want = c.at("expect");
  if (got.size() != want.size()) {
    return "expected " + std::to_string(want.size()) + " messages, got " +
           std::to_string(got.size()) + ": " + json(got).dump();
  }
  for (std::size_t i = 0; i < want.size(); ++i) {
    if (auto d = difference(want[i], got[i], "")) {
      return "message " + std::to_string(i) + " (" + want[i].value("type", "?") + ") " + *d;
    }
  }
  const std::string wantUi = c.value("ui", "none");
  if (uiName(ui) != wantUi) return "ui: expected " + wantUi + ", got " + uiName(ui);
  const std::string wantView = c.value("switch_view", "");
  if (switchView.value_or("") != wantView || switchView.has_value() != c.contains("switch_view")) {
    return "switch_view: expected " + (c.contains("switch_view") ? wantView : "none") + ", got " +
           switchView.value_or("none");
  }
  const std::string wantTarget = c.value("target", "");
  if (m.target() != wantTarget)
    return "target: expected \"" + wantTarget + "\", got \"" + m.target() + "\"";
  return std::nullopt;
}

json inputCases() {
  const auto path = test::sourceDir() / "tests" / "web" / "input_cases.json";
  const std::string text = test::readFile(path);
  if (text.empty()) throw std::runtime_error("cannot read " + path.string());
  return json::parse(text);
}

// The GLFW client and the browser viewer (web/input.js, tests/web/input_cases.js) are held to one
// table of cases: each maps every case as the table lists it.
TEST(InputCases, EveryCaseOfTheSharedTableMapsAsListed) {
  const json table = inputCases();
  ASSERT_TRUE(table.contains("cases") && table["cases"].is_array());
  EXPECT_GE(table["cases"].size(), 30u);
  int passed = 0;
  for (const json& c : table["cases"]) {
    const std::string name = c.value("name", "(unnamed)");
    std::optional<std::string> why;
    try {
      why = runCase(c);
    } catch (const std::exception& e) {
      why = std::string("threw ") + e.what();
    }
    if (why) {
      ADD_FAILURE() << name << ": " << *why;
    } else {
      ++passed;
    }
  }
  std::cout << passed << " of " << table["cases"].size() << " cases map as listed\n";
}

TEST(InputCases, TheKeyMapLinesAreTheTablesLines) {
  const json table = inputCases();
  ASSERT_TRUE(table.contains("keymap_lines"));
  const auto want = table["keymap_lines"].get<std::vector<std::string>>();
  const std::vector<std::string> got = keyMapLines();
  ASSERT_EQ(got.size(), want.size()) << "web/input.js's keyMapLines() prints the same lines";
  for (std::size_t i = 0; i < got.size(); ++i)
    EXPECT_EQ(got[i], want[i]) << "line " << i << " (web/input.js's keyMapLines() prints the same)";
}

}  // namespace
}  // namespace lensroom::client
