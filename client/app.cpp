#include "client/app.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "client/outline.h"
#include "client/still.h"
#include "client/study_text.h"
#include "protocol/cli.h"

namespace lensroom::client {
namespace {

using nlohmann::json;

// Defensive readers of server JSON: a member of the wrong type reads as the default.
std::string str(const json& j, const char* k, const std::string& d = "") {
  return j.is_object() && j.contains(k) && j[k].is_string() ? j[k].get<std::string>() : d;
}
double num(const json& j, const char* k, double d) {
  return j.is_object() && j.contains(k) && j[k].is_number() ? j[k].get<double>() : d;
}
bool flag(const json& j, const char* k, bool d) {
  return j.is_object() && j.contains(k) && j[k].is_boolean() ? j[k].get<bool>() : d;
}
glm::dvec3 vec3(const json& j, const char* k, glm::dvec3 d) {
  if (!j.is_object() || !j.contains(k) || !j[k].is_array() || j[k].size() != 3) return d;
  for (const auto& e : j[k]) {
    if (!e.is_number()) return d;
  }
  return {j[k][0].get<double>(), j[k][1].get<double>(), j[k][2].get<double>()};
}
glm::dquat quat(const json& j, const char* k) {
  if (!j.is_object() || !j.contains(k) || !j[k].is_array() || j[k].size() != 4) return {1, 0, 0, 0};
  for (const auto& e : j[k]) {
    if (!e.is_number()) return {1, 0, 0, 0};
  }
  const glm::dquat q(j[k][0].get<double>(), j[k][1].get<double>(), j[k][2].get<double>(),
                     j[k][3].get<double>());
  const double l = glm::length(q);
  return l > 0.5 ? q / l : glm::dquat(1, 0, 0, 0);
}
const json* userIn(const json& state, const std::string& id) {
  if (!state.is_object() || !state.contains("users") || !state["users"].is_array()) return nullptr;
  for (const auto& u : state["users"]) {
    if (str(u, "id") == id) return &u;
  }
  return nullptr;
}
const json kEmpty = json::object();
double aspectOf(const DecodedImage& img) {
  return img.height > 0 ? static_cast<double>(img.width) / img.height : 1.0;
}
const json& member(const json& j, const char* k) {
  return j.is_object() && j.contains(k) ? j[k] : kEmpty;
}

// Where parsed values land before they are checked (the token file is read, the size parsed).
struct RawArgs {
  std::string tokenFile, size;
  bool noHud = false;
};

// The client's command line, shared by the parser and --help so that both say the same.
std::unique_ptr<CLI::App> clientApp(ClientOptions& o, RawArgs& raw) {
  auto app = std::make_unique<CLI::App>(
      "Shows one view of a Lensroom session in a window and sends this user's input (protocol "
      "v1).",
      "lensroom-client");
  cli::addVersion(*app);
  app->add_option("url", o.url,
                  "ws://host[:port][/path] or wss://... (TLS), an IPv6 address in brackets "
                  "(ws://[::1]:8610); the port defaults to 8610 (443 for wss)")
      ->type_name("URL");
  app->add_option("--token-file", raw.tokenFile,
                  "read this user's token from FILE (its first line; keep it 0600)")
      ->type_name("FILE");
  app->add_option("--token", o.token,
                  "the token on the command line (other users of this machine can read it in the "
                  "process list: prefer --token-file or LENSROOM_TOKEN). Without either, the "
                  "token is taken from the environment, LENSROOM_TOKEN")
      ->type_name("T");
  app->add_option("--name", o.name, "display name sent in hello")->type_name("N");
  app->add_option("--ca", o.caFile,
                  "wss: trust the CA or self-signed certificate in FILE (PEM) instead of the "
                  "system's store (the certificate must name the URL's host)")
      ->type_name("FILE");
  app->add_option("--view", o.view,
                  "own (default), birdseye, or a user id: the view shown first (an observer, who "
                  "has no own view, starts on birdseye)")
      ->type_name("V");
  app->add_flag("--room", o.room,
                "meeting-room screen: the bird's-eye view large and a tile per user, with name "
                "and role, following users joining and leaving");
  app->add_flag("--windowed", o.windowed, "room mode in a window of --size instead of fullscreen");
  app->add_flag("--fullscreen", o.fullscreen, "fullscreen on the primary monitor");
  app->add_option("--size", raw.size, "window size WxH, sides 1..4096 (default 800x600)")
      ->type_name("WxH");
  app->add_flag("--no-hud", raw.noHud, "no HUD over the frame (F1 still shows the key map)");
  app->add_option("--stills", o.stillsDir,
                  "F12 saves the shown view there as PNG with a caption (default: the current "
                  "directory)")
      ->type_name("DIR");
  app->add_option("--tracker", o.tracker,
                  "drive the lens from a tracker: igtl://host:port (an OpenIGTLink server, e.g. "
                  "PLUS: TRANSFORM and POSITION messages) or a pose file (lines \"t_s x y z qw qx "
                  "qy qz\", played back in a loop)")
      ->type_name("SRC");
  app->add_option("--calibration", o.calibrationFile,
                  "scene-from-tracker 4x4 matrix, 16 numbers row major (default identity)")
      ->type_name("FILE");
  app->add_option("--tracker-timeout", o.trackerTimeoutS,
                  "no pose for S seconds shows TRACKING LOST (default 0.5)")
      ->type_name("S");
  app->add_option("--tracker-device", o.trackerDevice,
                  "only OpenIGTLink messages of this device name (default any)")
      ->type_name("NAME");
  std::string keys = "Keys (also F1 in the window):\n";
  for (const auto& l : keyMapLines()) keys += "  " + l + "\n";
  keys += "\nReconnects with backoff after a dropped connection and restores its subscription.";
  app->footer(keys);
  return app;
}

}  // namespace

const char* clientUsage() {
  static const std::string text = [] {
    ClientOptions o;
    RawArgs raw;
    return clientApp(o, raw)->help();
  }();
  return text.c_str();
}

ParsedArgs parseClientArgs(const std::vector<std::string>& args) {
  ParsedArgs r;
  ClientOptions o;
  RawArgs raw;
  auto fail = [&](const std::string& e) {
    r.error = e;
    return r;
  };
  const auto app = clientApp(o, raw);
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 reads it from the back
    app->parse(reversed);
  } catch (const CLI::CallForHelp&) {
    r.help = true;
    return r;
  } catch (const CLI::CallForVersion&) {
    r.version = true;
    return r;
  } catch (const CLI::ParseError& e) {
    return fail(e.what());
  }
  o.hud = !raw.noHud;
  if (app->count("--token-file") > 0 && raw.tokenFile.empty())
    return fail("--token-file needs a file");
  if (!raw.tokenFile.empty()) {
    std::ifstream in(raw.tokenFile);
    if (!in) return fail("--token-file: cannot read " + raw.tokenFile);
    std::string token;
    std::getline(in, token);
    while (!token.empty() && (token.back() == '\r' || token.back() == ' ')) token.pop_back();
    if (token.empty())
      return fail("--token-file: " + raw.tokenFile + " holds no token on its first line");
    if (o.token.empty()) o.token = token;
  }
  if (app->count("--ca") > 0 && o.caFile.empty()) return fail("--ca needs a PEM file");
  if (app->count("--view") > 0 && o.view.empty())
    return fail("--view needs a value (own, birdseye or a user id)");
  if (!raw.size.empty()) {
    int w = 0, h = 0;
    char x = 0, extra = 0;
    if (std::sscanf(raw.size.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x' || w < 1 ||
        h < 1 || w > 4096 || h > 4096) {
      return fail("--size: WxH with sides 1..4096, not " + raw.size);
    }
    o.width = w;
    o.height = h;
  }
  if (!(o.trackerTimeoutS > 0) || !std::isfinite(o.trackerTimeoutS)) {
    return fail("--tracker-timeout: seconds > 0, not " + std::to_string(o.trackerTimeoutS));
  }
  if (o.url.empty()) return fail("no server URL");
  std::string why;
  if (!parseServerUrl(o.url, &why)) return fail(why);
  if (o.token.empty()) {
    if (const char* env = std::getenv("LENSROOM_TOKEN")) o.token = env;
  }
  if (o.token.empty()) return fail("no token: give --token-file FILE, LENSROOM_TOKEN or --token");
  r.options = o;
  return r;
}

RoomLayout roomLayout(std::size_t users, int width, int height) {
  RoomLayout l;
  const float W = static_cast<float>(width), H = static_cast<float>(height);
  l.labelHeight = H >= 600 ? 24.0f : 14.0f;
  if (users == 0) {
    l.birdseye = {0, 0, W, H};
    return l;
  }
  // Bird's-eye on the left two thirds; the users' tiles in a grid on the right third, as many
  // columns as keep each tile at least a quarter of the panel's width.
  const float panelX = std::floor(W * 2.0f / 3.0f), panelW = W - panelX;
  l.birdseye = {0, 0, panelX, H};
  const std::size_t cols = users <= 3 ? 1 : (users <= 8 ? 2 : 3);
  const std::size_t rows = (users + cols - 1) / cols;
  const float cellW = panelW / static_cast<float>(cols), cellH = H / static_cast<float>(rows);
  for (std::size_t i = 0; i < users; ++i) {
    const float x = panelX + cellW * static_cast<float>(i % cols),
                y = cellH * static_cast<float>(i / cols);
    l.tiles.push_back(
        {x + 2, y + 2, std::max(1.0f, cellW - 4), std::max(1.0f, cellH - l.labelHeight - 4)});
  }
  return l;
}

ClientApp::ClientApp(ClientOptions options, std::unique_ptr<Window> window)
    : options_(std::move(options)), window_(std::move(window)) {
  showHud_ = options_.hud;
  SessionOptions so;
  std::string why;
  so.url = parseServerUrl(options_.url, &why).value_or(ServerUrl{});
  so.token = options_.token;
  so.name = options_.name;
  so.caFile = options_.caFile;
  shownView_ = options_.view == "own" ? "self" : options_.view;
  so.views =
      options_.room ? std::vector<std::string>{"birdseye"} : std::vector<std::string>{shownView_};
  session_ = std::make_unique<ClientSession>(so);
  if (!options_.tracker.empty()) {
    Calibration cal;
    if (!options_.calibrationFile.empty()) {
      auto c = loadCalibration(options_.calibrationFile, &why);
      if (!c) throw std::runtime_error(why);
      cal = *c;
    }
    if (options_.tracker.rfind("igtl://", 0) == 0) {
      const std::string hp = options_.tracker.substr(7);
      const auto colon = hp.rfind(':');
      // 18944: the OpenIGTLink default port.
      const int port = colon == std::string::npos ? 18944 : std::atoi(hp.c_str() + colon + 1);
      if (port < 1 || port > 65535)
        throw std::runtime_error("--tracker: bad port in " + options_.tracker);
      tracker_ = std::make_unique<IgtlTracker>(hp.substr(0, colon), port, cal,
                                               options_.trackerTimeoutS, options_.trackerDevice);
    } else {
      std::ifstream f(options_.tracker);
      if (!f) throw std::runtime_error("--tracker: cannot read " + options_.tracker);
      std::stringstream ss;
      ss << f.rdbuf();
      auto poses = parsePoseFile(ss.str(), &why);
      if (!poses) throw std::runtime_error(why);
      tracker_ =
          std::make_unique<PoseFileTracker>(std::move(*poses), cal, options_.trackerTimeoutS);
    }
  }
  if (window_) {
    WindowCallbacks cb;
    cb.key = [this](int k, int m) { key(k, m); };
    cb.mouseButton = [this](int b, bool p, int m) { mouseButton(b, p, m); };
    cb.cursor = [this](double x, double y, int m) { mouseMove(x, y, m); };
    cb.scroll = [this](double dy) { scroll(dy); };
    window_->setCallbacks(std::move(cb));
  }
}

ClientApp::~ClientApp() = default;

InputContext ClientApp::context() const {
  InputContext c;
  const json& st = session_->state();
  c.selfId = session_->selfId();
  c.role = str(member(session_->welcome(), "you"), "role");
  if (st.contains("users") && st["users"].is_array()) {
    for (const auto& u : st["users"]) {
      if (member(u, "lens").is_object() && !member(u, "lens").empty())
        c.userIds.push_back(str(u, "id"));
    }
  }
  const json& presets = member(session_->welcome(), "presets");
  if (presets.is_array()) {
    for (const auto& p : presets) {
      if (p.is_string()) c.presets.push_back(p.get<std::string>());
    }
  }
  // Views to switch between: one's own (if any), the bird's-eye view, every other user's.
  if (session_->viewId("self")) c.viewNames.push_back("self");
  c.viewNames.push_back("birdseye");
  for (const auto& id : c.userIds) {
    if (id != c.selfId) c.viewNames.push_back(id);
  }
  const std::string target = input_.target().empty() ? c.selfId : input_.target();
  if (const json* u = userIn(st, target)) {
    const json& lens = member(*u, "lens");
    c.lensOrientation = quat(lens, "orientation");
    c.lensShape = str(lens, "shape", c.lensShape);
    c.lensSizeMm = vec3(lens, "size", c.lensSizeMm);
    const json& regions = member(*u, "regions");
    c.focusMode = str(member(regions, "focus"), "mode", "volume");
    c.contextMode = str(member(regions, "context"), "mode", "volume");
    c.sculptMode = str(member(regions, "sculpt"), "mode", "hidden");
    c.focusChromadepth = flag(member(regions, "focus"), "chromadepth", false);
    const json& sub = member(member(regions, "focus"), "subvolume");
    if (sub.is_array() && sub.size() == 2 && sub[0].is_number() && sub[1].is_number())
      c.focusSubvolume = {sub[0].get<double>(), sub[1].get<double>()};
    const json& tr = member(*u, "trace");
    c.traceEnabled = flag(tr, "enabled", true);
    c.tracePaused = flag(tr, "paused", false);
    c.traceDistanceWeight = flag(tr, "distance_weight", true);
    c.traceSpanS = num(tr, "span_s", 3.0);
    c.traceWUser = num(tr, "w_user", 0.5);
    c.sliceSpanS = num(member(*u, "slice_history"), "span_s", 2.0);
    c.controlsTarget = str(*u, "controller") == c.selfId;
  }
  // The camera of the view shown.
  const json* cam = nullptr;
  if (shownView_ == "birdseye") {
    cam = &member(member(st, "birdseye"), "camera");
  } else if (const json* u = userIn(st, shownView_ == "self" ? c.selfId : shownView_)) {
    cam = &member(*u, "camera");
  }
  if (cam && cam->is_object()) {
    c.cameraView = shownView_;
    c.camera.orthographic = str(*cam, "projection") == "orthographic";
    c.camera.eye = vec3(*cam, "eye", c.camera.eye);
    c.camera.target = vec3(*cam, "target", c.camera.target);
    c.camera.up = vec3(*cam, "up", c.camera.up);
    c.camera.fovYDeg = num(*cam, "fov_y_deg", c.camera.fovYDeg);
    c.camera.orthoHeightMm = num(*cam, "ortho_height_mm", c.camera.orthoHeightMm);
    c.initialCamera = initialCameras_.try_emplace(shownView_, c.camera).first->second;
    const glm::dvec3 eye = vec3(*cam, "eye", {0, -100, 0}), at = vec3(*cam, "target", {0, 0, 0});
    const glm::dvec3 up = vec3(*cam, "up", {0, 0, 1});
    const glm::dvec3 fwd = at - eye;
    const glm::dvec3 right = glm::cross(fwd, up);
    if (glm::length(fwd) > 1e-9 && glm::length(right) > 1e-9) {
      c.cameraRight = glm::normalize(right);
      c.cameraUp = glm::normalize(glm::cross(c.cameraRight, fwd));
      const int h = window_ ? std::max(1, window_->height()) : options_.height;
      if (str(*cam, "projection") == "perspective") {
        glm::dvec3 lensPos = at;
        if (const json* u = userIn(st, target)) lensPos = vec3(member(*u, "lens"), "position", at);
        const double dist = std::max(1.0, glm::dot(lensPos - eye, glm::normalize(fwd)));
        const double fov = num(*cam, "fov_y_deg", 30.0) * 3.14159265358979323846 / 180.0;
        c.mmPerPixel = 2.0 * dist * std::tan(fov / 2.0) / h;
      } else {
        c.mmPerPixel = num(*cam, "ortho_height_mm", 100.0) / h;
      }
    }
  }
  return c;
}

void ClientApp::handle(const InputResult& r) {
  for (const auto& m : r.messages) session_->send(m);
  switch (r.ui) {
    case UiAction::ToggleKeyMap:
      showKeyMap_ = !showKeyMap_;
      break;
    case UiAction::ToggleHud:
      showHud_ = !showHud_;
      break;
    case UiAction::SaveStill:
      saveStill();
      break;
    case UiAction::StoreView:
      // The server renders the view at full quality and answers `stored` (or an error).
      session_->send({{"type", "store_view"}, {"view", options_.room ? "birdseye" : shownView_}});
      break;
    case UiAction::Quit:
      quit_ = true;
      break;
    case UiAction::None:
      break;
  }
  if (r.switchView) switchView(*r.switchView);
}

bool ClientApp::saveStill(std::filesystem::path* written) {
  // Room mode saves the large bird's-eye view.
  const std::string view = options_.room ? "birdseye" : shownView_;
  const auto id = session_->viewId(view);
  const ViewFrame* f = id ? session_->frame(*id) : nullptr;
  std::string why = "no frame of view " + view + " yet";
  std::filesystem::path path;
  bool ok = false;
  if (f != nullptr) {
    const json& you = member(session_->welcome(), "you");
    const StillInfo info{.userId = session_->selfId(),
                         .userName = str(you, "name", options_.name),
                         .role = str(you, "role"),
                         .view = view,
                         .header = f->header,
                         .chromaSubsampled = f->image.chromaSubsampled};
    ok = client::saveStill(options_.stillsDir, f->image, info, &path, &why);
  }
  notice_ = ok ? "saved " + path.string() : "still not saved: " + why;
  noticeAt_ = Clock::now();
  std::cerr << "lensroom-client: " << notice_ << "\n";
  if (written && ok) *written = path;
  return ok;
}

void ClientApp::switchView(const std::string& name) {
  if (options_.room || name == shownView_) return;
  shownView_ = name;
  session_->setSubscription({name});
}

void ClientApp::key(int k, int mods) {
  const InputContext c = context();
  // V and Tab step from the view shown now (it may have been chosen by --view, or the list may
  // have changed as users came and went).
  const auto shown = std::find(c.viewNames.begin(), c.viewNames.end(), shownView_);
  if (shown != c.viewNames.end())
    input_.setViewIndex(static_cast<int>(shown - c.viewNames.begin()));
  handle(input_.key(k, mods, c));
}
void ClientApp::mouseButton(int b, bool pressed, int mods) {
  input_.mouseButton(b, pressed, mods);
}
void ClientApp::mouseMove(double x, double y, int mods) {
  input_.mouseMove(x, y, mods, context());
}
void ClientApp::scroll(double dy) {
  input_.scroll(dy, context());
}

void ClientApp::updateRoomSubscription() {
  std::vector<std::string> users;
  const json& st = session_->state();
  if (st.contains("users") && st["users"].is_array()) {
    for (const auto& u : st["users"]) {
      // Tiles for connected users with a view (observers have none).
      if (flag(u, "connected", true) && member(u, "view").is_number())
        users.push_back(str(u, "id"));
    }
  }
  if (users == roomUsers_ && session_->connects() == lastConnects_) return;
  roomUsers_ = users;
  std::vector<std::string> views{"birdseye"};
  views.insert(views.end(), users.begin(), users.end());
  session_->setSubscription(views);
}

bool ClientApp::step() {
  if (window_) window_->pollEvents();
  session_->poll();
  const bool welcomed = session_->connects() != lastConnects_;
  if (session_->link() == Link::Connected) {
    if (welcomed && !options_.room && shownView_ == "self" && !session_->viewId("self")) {
      std::cerr << "lensroom-client: this user has no own view (an observer): showing the "
                   "bird's-eye view\n";
      shownView_ = "birdseye";
      session_->setSubscription({shownView_});
    }
    if (options_.room) updateRoomSubscription();
    lastConnects_ = session_->connects();
    // Resize the server-side viewport with the window (one's own view or the bird's-eye view;
    // other users' views keep the size their owners set).
    if (window_ && !options_.room && (shownView_ == "self" || shownView_ == "birdseye")) {
      session_->setViewport(shownView_, window_->width(), window_->height());
    } else if (window_ && options_.room &&
               str(member(session_->welcome(), "you"), "role") != "observer") {
      // (An observer may only watch: asking would be refused; the client scales what it gets.)
      const RoomLayout l = roomLayout(roomUsers_.size(), window_->width(), window_->height());
      session_->setViewport("birdseye", static_cast<int>(l.birdseye.w),
                            static_cast<int>(l.birdseye.h));
    }
    if (tracker_) {
      if (auto p = tracker_->poll(TrackerClock::now())) {
        const protocol::LensPose m{.target = input_.messageTarget(),
                                   .position = p->position,
                                   .orientation = p->orientation,
                                   .deviceTimeUs = std::max<std::int64_t>(0, p->deviceTimeUs)};
        if (session_->send(protocol::toJson(m)) >= 0) ++trackerPosesSent_;
      }
    }
    for (auto& m : input_.flush()) session_->send(std::move(m));
  } else {
    input_.flush();  // input while disconnected is dropped, not replayed later
  }
  if (window_) draw();
  return !quit_ && !(window_ && window_->shouldClose());
}

std::string ClientApp::trackerStatus() const {
  return tracker_ ? tracker_->status(TrackerClock::now()) : "";
}

HudInfo ClientApp::hudInfo() const {
  HudInfo h;
  const json& you = member(session_->welcome(), "you");
  h.name = str(you, "name", options_.name);
  h.role = str(you, "role", "?");
  h.view = shownView_;
  h.acting = input_.target().empty() ? "own lens" : "lens of " + input_.target();
  const json& st = session_->state();
  h.patient = patientLine(session_->welcome());
  h.label = labelLine(st, input_.target().empty() ? str(you, "id") : input_.target());
  if (st.contains("users") && st["users"].is_array()) {
    for (const auto& u : st["users"]) {
      const std::string controller = str(u, "controller");
      const json& locks = member(u, "locks");
      std::string lockText;
      if (flag(locks, "depth_only", false)) {
        lockText = "depth only";
      } else {
        static const char* names[2][3] = {{"tx", "ty", "tz"}, {"rx", "ry", "rz"}};
        const char* keys[2] = {"translation", "rotation"};
        for (int k = 0; k < 2; ++k) {
          const json& a = member(locks, keys[k]);
          for (int i = 0; i < 3 && a.is_array() && a.size() == 3; ++i) {
            if (a[static_cast<std::size_t>(i)].is_boolean() &&
                a[static_cast<std::size_t>(i)].get<bool>()) {
              lockText += (lockText.empty() ? "" : " ") + std::string(names[k][i]);
            }
          }
        }
      }
      if (controller.empty() && lockText.empty()) continue;
      std::string line =
          controller.empty() ? str(u, "id") : controller + " controls " + str(u, "id");
      if (!lockText.empty()) line += " (locked: " + lockText + ")";
      h.control.push_back(line);
    }
  }
  h.connection = session_->linkText();
  if (const auto id = session_->viewId(shownView_)) {
    if (const ViewFrame* f = session_->frame(*id)) {
      h.depthValid = (f->header.flags & protocol::kFrameDepthValid) != 0;
      h.contextDepthMm = f->header.contextDepthMm;
      h.lensStart = f->header.lensStart;
      h.lensEnd = f->header.lensEnd;
      h.subvolumeStart = f->header.subvolumeStart;
      h.subvolumeEnd = f->header.subvolumeEnd;
    }
  }
  const auto now = Clock::now();
  double shown = 0;
  for (const auto& t : shown_) shown += (now - t <= std::chrono::seconds(1)) ? 1 : 0;
  h.fps = shown;
  h.latencyMs = session_->latencyMs();
  h.decodeFailures = session_->decodeFailures();
  // A server error stays on screen for 5 s.
  if (!session_->lastError().empty() && now - session_->lastErrorAt() < std::chrono::seconds(5))
    h.error = session_->lastError();
  if (tracker_) h.tracker = tracker_->status(TrackerClock::now());
  if (!notice_.empty() && now - noticeAt_ < std::chrono::seconds(5)) h.notice = notice_;
  if (!session_->lastStored().empty() && now - session_->lastStoredAt() < std::chrono::seconds(5) &&
      session_->lastStoredAt() > noticeAt_)
    h.notice = session_->lastStored();
  return h;
}

void ClientApp::draw() {
  Window& w = *window_;
  w.beginFrame();
  const int W = w.width(), H = w.height();
  std::vector<HudVertex> overlay;
  if (!options_.room) {
    if (const auto id = session_->viewId(shownView_)) {
      if (const ViewFrame* f = session_->frame(*id)) {
        w.drawImage(0, f->image, f->count, 0, 0, static_cast<float>(W), static_cast<float>(H));
        if (shownView_ == "birdseye") {
          appendOutlines(overlay,
                         lensOutlines(session_->state(), aspectOf(f->image),
                                      Rect{0, 0, static_cast<float>(W), static_cast<float>(H)}));
        }
        if (f->count != lastShownCount_) {
          lastShownCount_ = f->count;
          shown_.push_back(Clock::now());
        }
      }
    }
  } else {
    const RoomLayout l = roomLayout(roomUsers_.size(), W, H);
    auto fit = [](const Rect& r, const DecodedImage& img) {
      const float s =
          std::min(r.w / static_cast<float>(img.width), r.h / static_cast<float>(img.height));
      const float w2 = img.width * s, h2 = img.height * s;
      return Rect{r.x + (r.w - w2) / 2, r.y + (r.h - h2) / 2, w2, h2};
    };
    if (const auto id = session_->viewId("birdseye")) {
      if (const ViewFrame* f = session_->frame(*id)) {
        const Rect r = fit(l.birdseye, f->image);
        w.drawImage(0, f->image, f->count, r.x, r.y, r.w, r.h);
        appendOutlines(overlay, lensOutlines(session_->state(), aspectOf(f->image), r), 2.0f,
                       l.labelHeight >= 20 ? 2.0f : 1.0f);
        if (f->count != lastShownCount_) {
          lastShownCount_ = f->count;
          shown_.push_back(Clock::now());
        }
      }
    }
    const float scale = l.labelHeight >= 20 ? 2.0f : 1.0f;
    for (std::size_t i = 0; i < roomUsers_.size() && i < l.tiles.size(); ++i) {
      const Rect& t = l.tiles[i];
      appendRect(overlay, t.x - 1, t.y - 1, t.w + 2, t.h + 2, {0.3f, 0.3f, 0.3f, 1.0f});
      if (const auto id = session_->viewId(roomUsers_[i])) {
        if (const ViewFrame* f = session_->frame(*id)) {
          const Rect r = fit(t, f->image);
          w.drawImage(static_cast<int>(i) + 1, f->image, f->count, r.x, r.y, r.w, r.h);
        }
      }
      const json* u = userIn(session_->state(), roomUsers_[i]);
      std::string label =
          u ? str(*u, "name", roomUsers_[i]) + " (" + str(*u, "role") + ")" : roomUsers_[i];
      if (u && !str(*u, "controller").empty()) label += " <- " + str(*u, "controller");
      appendText(overlay, t.x + 2, t.y + t.h + 4, label, {1, 1, 1, 1}, scale);
    }
  }
  while (!shown_.empty() && Clock::now() - shown_.front() > std::chrono::seconds(1))
    shown_.pop_front();
  if (keepPixels_) lastPixels_ = w.readPixels();
  if (showHud_) {
    const std::vector<HudVertex> hud = buildHud(hudInfo(), W, H);
    overlay.insert(overlay.end(), hud.begin(), hud.end());
  }
  if (showKeyMap_) {
    const std::vector<HudVertex> keys = buildKeyMap(keyMapLines(), W, H);
    overlay.insert(overlay.end(), keys.begin(), keys.end());
  }
  w.drawTriangles(overlay);
  if (keepPixels_) lastOverlay_ = std::move(overlay);
  w.endFrame();
}

int runClient(const ClientOptions& options) {
  std::string why;
  WindowOptions wo;
  wo.width = options.width;
  wo.height = options.height;
  wo.fullscreen = options.fullscreen || (options.room && !options.windowed);
  wo.title = options.room ? "Lensroom: meeting room"
                          : "Lensroom: " + (options.name.empty() ? options.view : options.name);
  auto window = Window::open(wo, &why);
  if (!window) {
    std::cerr << "lensroom-client: " << why << "\n";
    return 1;
  }
  std::unique_ptr<ClientApp> app;
  try {
    app = std::make_unique<ClientApp>(options, std::move(window));
  } catch (const std::exception& e) {
    std::cerr << "lensroom-client: " << e.what() << "\n";
    return 2;
  }
  // At most 60 iterations per second: input is flushed once per iteration, so poses never go
  // out faster than the display shows frames.
  const auto period = std::chrono::microseconds(16667);
  auto next = Clock::now();
  while (app->step()) {
    next += period;
    const auto now = Clock::now();
    if (next > now) {
      std::this_thread::sleep_until(next);
    } else {
      next = now;
    }
  }
  return 0;
}

}  // namespace lensroom::client
