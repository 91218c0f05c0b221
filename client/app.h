#pragma once
// The client application: command line, the loop that joins session, input, tracker, HUD and
// window, and the meeting-room layout. main.cpp only calls runClient().
#include <chrono>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "client/input.h"
#include "client/session.h"
#include "client/tracker.h"
#include "client/window.h"

namespace lensroom::client {

struct ClientOptions {
  std::string url;
  std::string token;
  std::string name;
  std::string caFile;        // wss: trust this CA or self-signed certificate (PEM)
  std::string view = "own";  // own, birdseye or a user id
  bool room = false;
  bool windowed = false;  // room mode in a window of width x height, not fullscreen
  bool fullscreen = false;
  bool hud = true;
  int width = 800, height = 600;
  // igtl://host:port (an OpenIGTLink server such as PLUS) or a recorded pose file.
  std::string tracker;
  std::string calibrationFile;   // 4x4 scene-from-tracker matrix, row major, 16 numbers
  double trackerTimeoutS = 0.5;  // no pose for this long: tracking lost
  std::string trackerDevice;     // only OpenIGTLink messages of this device name ("": any)
  std::string stillsDir = ".";   // F12 saves the shown view here (client/still.h)
};

// The command line (CLI11, as every Lensroom program's): --help and --version set their flag,
// a mistake sets `error`, else `options` holds what to run.
struct ParsedArgs {
  std::optional<ClientOptions> options;  // nothing with help, version or an error
  bool help = false;
  bool version = false;
  std::string error;
};
ParsedArgs parseClientArgs(const std::vector<std::string>& args);
const char* clientUsage();

// Room mode: the bird's-eye view large on the left, one tile per user on the right (a column or
// a grid), each tile keeping room for its label below the image.
struct RoomLayout {
  Rect birdseye;
  std::vector<Rect> tiles;  // image rectangles, one per user
  float labelHeight = 0;    // below each tile
};
RoomLayout roomLayout(std::size_t users, int width, int height);

class ClientApp {
 public:
  // The window may be null (a headless client: the session and input still work).
  ClientApp(ClientOptions options, std::unique_ptr<Window> window);
  ~ClientApp();

  // One loop iteration: events, network, tracker, input flush, drawing. False once the window
  // is closing or Esc was pressed.
  bool step();
  // Input as the window delivers it (tests call these to play a user).
  void key(int key, int mods);
  void mouseButton(int button, bool pressed, int mods);
  void mouseMove(double x, double y, int mods);
  void scroll(double dy);

  ClientSession& session() { return *session_; }
  Window* window() { return window_.get(); }
  InputMapper& input() { return input_; }
  InputContext context() const;
  // The view shown (single-view mode), as a subscription name.
  const std::string& shownView() const { return shownView_; }
  // The user ids shown as room tiles (room mode).
  const std::vector<std::string>& roomUsers() const { return roomUsers_; }
  std::vector<std::uint8_t> lastPixels() const { return lastPixels_; }
  // Keep a copy of each drawn frame's pixels (before the HUD) in lastPixels(), and the triangles
  // drawn over them (room labels, HUD, key map) in lastOverlay() (tests).
  void keepPixels(bool on) { keepPixels_ = on; }
  const std::vector<HudVertex>& lastOverlay() const { return lastOverlay_; }
  // The lens poses sent for the tracker so far.
  std::uint64_t trackerPosesSent() const { return trackerPosesSent_; }
  // The tracker's state as the HUD shows it ("" without a tracker).
  std::string trackerStatus() const;
  // What the HUD shows now (from the welcome, the newest state and frame, the session's counters).
  HudInfo hudInfo() const;
  // F12: the shown view's newest frame (room mode: the bird's-eye view) as a captioned PNG in
  // --stills; the HUD says where it went or why not. *written names the file.
  bool saveStill(std::filesystem::path* written = nullptr);

 private:
  void handle(const InputResult& r);
  void switchView(const std::string& name);
  void updateRoomSubscription();
  void draw();

  ClientOptions options_;
  std::unique_ptr<Window> window_;
  std::unique_ptr<ClientSession> session_;
  std::unique_ptr<TrackerSource> tracker_;
  InputMapper input_;
  std::string shownView_ = "self";
  std::vector<std::string> roomUsers_;
  bool showKeyMap_ = false, showHud_ = true, quit_ = false;
  std::uint64_t lastConnects_ = 0;
  std::uint64_t trackerPosesSent_ = 0;
  bool keepPixels_ = false;
  std::vector<std::uint8_t> lastPixels_;
  std::vector<HudVertex> lastOverlay_;
  std::deque<Clock::time_point> shown_;  // when frames were drawn (the display fps)
  std::uint64_t lastShownCount_ = 0;
  // Each view's camera as this client first saw it (R resets the shown view to it).
  mutable std::map<std::string, ViewCameraState> initialCameras_;
  std::string trackerWarned_;
  std::string notice_;  // "saved FILE" or why not, on the HUD for 5 s
  Clock::time_point noticeAt_{};
};

// Runs the client until the window closes; the process exit code.
int runClient(const ClientOptions& options);

}  // namespace lensroom::client
