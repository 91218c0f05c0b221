#include "client/meeting/meeting.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/jpeg_decoder.h"
#include "client/meeting/contact_sheet.h"
#include "client/outline.h"
#include "client/png_codec.h"
#include "client/session.h"
#include "client/still.h"
#include "client/ws_connection.h"
#include "protocol/frame_header.h"
#include "protocol/messages.h"

namespace lensroom::client::meeting {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

std::atomic<bool> gInterrupted{false};
extern "C" void onInterrupt(int) {
  gInterrupted = true;
}

double msSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

// ---- the server process -------------------------------------------------------------------

// lensroom-serve as a child: its stdout and stderr go to server.log; the start-up lines give the
// port and the generated tokens. The child dies with this process (PR_SET_PDEATHSIG).
class ServeProcess {
 public:
  ~ServeProcess() { stop(); }

  bool start(const MeetingOptions& o, const fs::path& logFile, std::string* why) {
    std::vector<std::string> args{o.serveBinary, "--port", "0"};
    if (!o.scene.empty()) args.insert(args.end(), {"--scene", o.scene});
    if (!o.renderer.empty()) args.insert(args.end(), {"--renderer", o.renderer});
    if (!o.stillCodec.empty()) args.insert(args.end(), {"--still-codec", o.stillCodec});
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    int fds[2];
    if (::pipe(fds) != 0) {
      *why = std::string("pipe: ") + std::strerror(errno);
      return false;
    }
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ < 0) {
      *why = std::string("fork: ") + std::strerror(errno);
      return false;
    }
    if (pid_ == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (::getppid() != parent) ::_exit(1);
      ::dup2(fds[1], STDOUT_FILENO);
      ::dup2(fds[1], STDERR_FILENO);
      ::close(fds[0]);
      ::close(fds[1]);
      ::execv(argv[0], argv.data());
      std::fprintf(stderr, "cannot run %s: %s\n", argv[0], std::strerror(errno));
      ::_exit(127);
    }
    ::close(fds[1]);
    reader_ = std::thread([this, fd = fds[0], logFile] { readOutput(fd, logFile); });
    // The server loads the volumes before it listens: up to a minute on a loaded machine.
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, std::chrono::seconds(120),
                 [&] { return port_ > 0 || ended_ || gInterrupted; });
    if (port_ > 0) return true;
    *why = ended_ ? "lensroom-serve ended before it listened:\n" + lastLines_
                  : "lensroom-serve did not say where it listens within 120 s:\n" + lastLines_;
    return false;
  }

  int port() const { return port_; }
  std::string url() const { return url_; }
  std::string token(const std::string& user) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = tokens_.find(user);
    return it == tokens_.end() ? "" : it->second;
  }
  std::string scene() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return scene_;
  }

  void stop() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      // It stops within a second or two; a stuck one is killed.
      for (int i = 0; i < 100; ++i) {
        if (::waitpid(pid_, nullptr, WNOHANG) == pid_) {
          pid_ = -1;
          break;
        }
        std::this_thread::sleep_for(milliseconds(50));
      }
      if (pid_ > 0) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, nullptr, 0);
        pid_ = -1;
      }
    }
    if (reader_.joinable()) reader_.join();
  }

 private:
  void readOutput(int fd, const fs::path& logFile) {
    std::ofstream log(logFile);
    FILE* f = ::fdopen(fd, "r");
    char line[8192];
    while (f && std::fgets(line, sizeof line, f) != nullptr) {
      log << line << std::flush;
      std::lock_guard<std::mutex> lock(mutex_);
      lastLines_ += line;
      if (lastLines_.size() > 4000) lastLines_.erase(0, lastLines_.size() - 4000);
      std::string s(line);
      while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
      // "token for ID (ROLE): TOKEN", "scene: PATH", "... ws://127.0.0.1:PORT/ (renderer R)"
      if (s.rfind("token for ", 0) == 0) {
        const auto sp = s.find(' ', 10), colon = s.rfind(": ");
        if (sp != std::string::npos && colon != std::string::npos)
          tokens_[s.substr(10, sp - 10)] = s.substr(colon + 2);
      } else if (s.rfind("scene: ", 0) == 0) {
        scene_ = s.substr(7);
      } else if (const auto at = s.find("ws://127.0.0.1:"); at != std::string::npos && port_ == 0) {
        url_ = s.substr(at, s.find(' ', at) - at);
        port_ = std::atoi(s.c_str() + at + 15);
        cv_.notify_all();
      }
    }
    if (f) std::fclose(f);
    std::lock_guard<std::mutex> lock(mutex_);
    ended_ = true;
    cv_.notify_all();
  }

  pid_t pid_ = -1;
  std::thread reader_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  int port_ = 0;                               // guarded by mutex_ (written once)
  bool ended_ = false;                         // guarded by mutex_
  std::string url_, scene_, lastLines_;        // guarded by mutex_
  std::map<std::string, std::string> tokens_;  // guarded by mutex_
};

// ---- the people in the meeting ------------------------------------------------------------

struct ReceivedFrame {
  protocol::FrameHeader header;
  std::string file;  // relative to the output directory
  Clock::time_point at;
};

// One user's connection, speaking protocol v1 like the GLFW client does.
class Participant {
 public:
  Participant(std::string id, std::string role) : id_(std::move(id)), role_(std::move(role)) {}
  const std::string& id() const { return id_; }
  const std::string& role() const { return role_; }

  bool join(int port, const std::string& token, std::string* why) {
    WsOptions o;
    o.port = port;
    conn_ = WsConnection::connect(o, std::chrono::seconds(20), why);
    if (!conn_) return false;
    conn_->sendText(protocol::toJson(protocol::Hello{.token = token, .name = role_}).dump());
    const auto end = Clock::now() + std::chrono::seconds(20);
    while (Clock::now() < end && welcome_.is_null() && conn_->open()) pump(milliseconds(50));
    if (welcome_.is_null()) {
      *why = "no welcome for " + id_ + (errors.empty() ? "" : ": " + errors.back().dump());
      return false;
    }
    return true;
  }
  // Sends with a fresh seq; returns it.
  std::int64_t send(json m) {
    const std::int64_t s = seq_++;
    m["seq"] = s;
    conn_->sendText(m.dump());
    return s;
  }
  // Handles everything that has arrived (waiting up to `wait` for the first); true if anything did.
  bool pump(milliseconds wait) {
    bool any = false;
    while (auto m = conn_->receive(wait)) {
      wait = milliseconds(0);
      any = true;
      if (m->binary) {
        if (onFrame) onFrame(*this, m->data);
        continue;
      }
      // Checked like the client checks any server's messages: a bad one is reported and skipped.
      std::string type;
      json j;
      try {
        j = client::checkServerMessage(m->text(), &type);
      } catch (const std::exception& e) {
        std::cerr << "lensroom-meeting: bad server message ignored: " << e.what() << "\n";
        continue;
      }
      if (type == "welcome") {
        welcome_ = j;
      } else if (type == "state") {
        state_ = j;
      } else if (type == "ack" || type == "error") {
        if (j.contains("seq") && j["seq"].is_number_integer())
          replies[j["seq"].get<std::int64_t>()] = j;
        if (type == "error") errors.push_back(j);
      }
    }
    return any;
  }
  bool open() const { return conn_ && conn_->open(); }
  // Welcome view ids by name ("birdseye", user ids).
  std::map<std::uint32_t, std::string> viewNames() const {
    std::map<std::uint32_t, std::string> v;
    for (const auto& e : welcome_.value("views", json::array()))
      v[e.value("id", 0u)] = e.value("name", "");
    return v;
  }
  const json& state() const { return state_; }
  const json& welcome() const { return welcome_; }
  std::optional<std::uint32_t> ownView() const {
    const auto you = welcome_.find("you");  // checked: an object with a "view" member
    if (you == welcome_.end()) return std::nullopt;
    const json& v = you->at("view");
    if (v.is_number_unsigned()) return v.get<std::uint32_t>();
    return std::nullopt;
  }

  std::map<std::int64_t, json> replies;  // ack or error by seq
  std::vector<json> errors;              // every error, in order
  std::function<void(Participant&, const std::vector<std::uint8_t>&)> onFrame;
  std::uint64_t framesReceived = 0;
  std::map<std::uint32_t, protocol::FrameHeader> newestFull;  // per view id

 private:
  std::string id_, role_;
  std::unique_ptr<WsConnection> conn_;
  json welcome_, state_;
  std::int64_t seq_ = 1;
};

// ---- the script ---------------------------------------------------------------------------

struct Sent {
  Participant* who;
  std::int64_t seq;
  std::string type;
  bool continuous = false;  // not acknowledged (frame headers echo it); only errors come back
  std::string expectError;  // "": must be accepted; "*": must be refused (any code); else that code
};

struct StepRecord {
  int number = 0;
  std::string title;
  std::vector<std::string> changes;  // views this step must change
  bool settled = false;
  double ms = 0;
  std::map<std::string, int> frames;         // frames per view received in this step
  std::map<std::string, std::string> shown;  // the view's frame at the end of the step
  std::set<std::string> unchanged;           // views that got no frame in this step
  json errors = json::array();
  json frameList = json::array();  // every frame the screen received in this step
  std::vector<std::string> problems;
  json state;  // the session's state at the end of the step (the bird's-eye outlines)
};

class Meeting {
 public:
  Meeting(const MeetingOptions& o, std::ostream& out) : o_(o), out_(out) {}

  int run() {
    const fs::path dir = o_.outDir;
    std::error_code ec;
    fs::create_directories(dir / "frames", ec);
    if (ec) return fatal("cannot create " + (dir / "frames").string() + ": " + ec.message());
    // A clean directory: frames of an earlier run would mix with this one's.
    for (const auto& e : fs::directory_iterator(dir / "frames", ec)) fs::remove(e.path(), ec);
    log_.open(dir / "meeting.log");
    say("starting " + o_.serveBinary +
        " on a free loopback port (its output: " + (dir / "server.log").string() + ")");
    std::string why;
    if (!serve_.start(o_, dir / "server.log", &why)) return fatal(why);
    say("server " + serve_.url() + ", scene " + serve_.scene());

    rad_ = std::make_unique<Participant>("radiologist", "radiologist");
    sur_ = std::make_unique<Participant>("surgeon", "surgeon");
    screen_ = std::make_unique<Participant>("observer", "observer");
    for (Participant* p : {rad_.get(), sur_.get(), screen_.get()}) {
      const std::string token = serve_.token(p->id());
      if (token.empty()) return fatal("lensroom-serve printed no token for " + p->id());
      if (!p->join(serve_.port(), token, &why)) return fatal(why);
      p->onFrame = [this](Participant& who, const std::vector<std::uint8_t>& data) {
        frame(who, data);
      };
    }
    viewNames_ = screen_->viewNames();
    for (const auto& [id, name] : viewNames_) {
      if (name == "birdseye" || name == rad_->id() || name == sur_->id()) views_.push_back(name);
    }
    if (views_.size() != 3)
      return fatal("the server's views are not birdseye, radiologist and surgeon");
    say("joined: " + rad_->id() + ", " + sur_->id() + " and the meeting-room screen (" +
        screen_->id() + ")");

    for (auto& s : script()) {
      if (gInterrupted || lost_) break;
      runStep(s);
    }
    serve_.stop();
    if (gInterrupted) say("interrupted");
    return finish(dir);
  }

 private:
  struct Step {
    std::string title;
    // The user whose last input of the step changes `changes`: the step has settled when that
    // user's connection got a full-quality frame of each such view that includes the input (frame
    // headers echo the connection's last applied seq). Null: the first frames of every view.
    Participant* actor = nullptr;
    std::vector<std::string> changes;
    std::function<void()> act;
  };

  // The meeting, step by step. Everything a user does goes through the protocol; nothing animates
  // unless a step says so (the trace is off until its step), so every step ends in a still frame.
  // Every connection subscribes to every view, so each user's own frames echo its inputs.
  std::vector<Step> script() {
    const std::string W = std::to_string(o_.width), H = std::to_string(o_.height);
    const std::string R = rad_->id(), S = sur_->id();
    Participant* rad = rad_.get();
    Participant* sur = sur_.get();
    return {
        {"both join, " + W + "x" + H + " viewports, every view subscribed",
         nullptr,
         {"birdseye", R, S},
         [this] {
           const std::size_t first = sent_.size();
           for (const auto& [p, view] :
                {std::pair{rad_.get(), "self"}, {rad_.get(), "birdseye"}, {sur_.get(), "self"}}) {
             send(*p, protocol::ViewportSet{view, o_.width, o_.height});
           }
           for (Participant* p : {rad_.get(), sur_.get()})
             send(*p, protocol::TraceSettings{.enabled = false});
           // The three connections are not ordered with one another: a subscription the server
           // reads before the radiologist's viewports would draw the views' first frames at the
           // default size. So nobody subscribes before the viewports are acknowledged.
           awaitReplies(first);
           for (Participant* p : {rad_.get(), sur_.get(), screen_.get()}) {
             send(*p, protocol::Subscribe{views_});
           }
         }},
        {"radiologist: the focus shows a 2D slice",
         rad,
         {R},
         [this] { send(*rad_, protocol::SetAssignment{.region = "focus", .mode = "slice"}); }},
        {"radiologist: scrolls the slice deeper",
         rad,
         {R},
         [this] {
           for (int i = 0; i < 4; ++i) {
             if (i > 0) pause(milliseconds(80));
             send(*rad_, protocol::SliceScroll{.delta = 0.08});
           }
         }},
        {"radiologist: sub-volume with pseudo-chromadepth",
         rad,
         {R},
         [this] {
           send(*rad_, protocol::SetAssignment{.region = "focus",
                                               .mode = "subvolume",
                                               .subvolume = std::array<double, 2>{0.2, 0.8},
                                               .subvolumeFromHistory = false,
                                               .chromadepth = true});
         }},
        {"surgeon: trace on while the lens moves, frozen",
         sur,
         {S},
         [this] {
           send(*sur_, protocol::TraceSettings{
                           .spanS = 3.0, .paused = false, .enabled = true, .wUser = 0.8});
           for (int i = 0; i < 6; ++i) {
             pause(milliseconds(120));
             send(*sur_, protocol::LensNudge{.translateMm = {5.0, 0.0, 0.0}});
           }
           pause(milliseconds(120));
           send(*sur_, protocol::TraceSettings{.paused = true});
         }},
        // The radiologist's own view and the bird's-eye view (which shows every lens with its
        // interior) hide a save at the radiologist's lens, since the lens wins over the sculpt
        // region; the save shows in the surgeon's view, and in the others once the lens moves on.
        {"radiologist: saves the lens pose (sculpt)",
         rad,
         {S},
         [this] { send(*rad_, protocol::Sculpt{protocol::Sculpt::Action::Save}); }},
        {"radiologist: moves the lens, saves again",
         rad,
         {"birdseye", R, S},
         [this] {
           send(*rad_, protocol::LensNudge{.translateMm = {-25.0, 10.0, 0.0}});
           pause(milliseconds(100));
           send(*rad_, protocol::Sculpt{protocol::Sculpt::Action::Save});
         }},
        {"radiologist: undoes the last save",
         rad,
         {S},
         [this] { send(*rad_, protocol::Sculpt{protocol::Sculpt::Action::Undo}); }},
        {"radiologist: controls the surgeon's lens, depth only, 30 mm in",
         rad,
         {S},
         [this, S] {
           send(*rad_, protocol::TakeControl{S});
           send(*rad_, protocol::LockDof{.target = S, .depthOnly = true});
           send(*rad_, protocol::LensNudge{.target = S, .translateMm = {0.0, 0.0, 30.0}});
         }},
        {"surgeon: moves the locked lens sideways: refused",
         sur,
         {},
         [this] {
           send(*sur_, protocol::LensNudge{.translateMm = {10.0, 0.0, 0.0}}, "*");
         }},
        {"radiologist: releases control (and the locks)",
         rad,
         {},
         [this, S] { send(*rad_, protocol::ReleaseControl{S}); }},
        {"radiologist: a box lens, 40 % larger (lens_shape)",
         rad,
         {"birdseye", R},
         [this] {
           glm::dvec3 size(20.0, 20.0, 40.0);
           const json& lens = userOf(rad_->state(), rad_->id()).value("lens", json::object());
           if (lens.contains("size") && lens["size"].is_array() && lens["size"].size() == 3)
             size = {lens["size"][0].get<double>(), lens["size"][1].get<double>(),
                     lens["size"][2].get<double>()};
           send(*rad_, protocol::LensShape{.shape = "box", .sizeMm = size * 1.4});
         }},
        {"radiologist: turns the view 40 degrees about its target (orbit)",
         rad,
         {R},
         [this] {
           const ViewCamera cam = ViewCamera::fromJson(
               userOf(rad_->state(), rad_->id()).value("camera", json::object()));
           const glm::dquat turn = glm::angleAxis(glm::radians(40.0), glm::normalize(cam.up));
           send(*rad_, protocol::CameraSet{.eye = cam.target + turn * (cam.eye - cam.target)});
         }},
        {"radiologist: saves a lossless still of the view (F12)", rad, {}, [this] { saveStill(); }},
    };
  }

  static const json& userOf(const json& state, const std::string& id) {
    static const json kNone = json::object();
    if (!state.is_object() || !state.contains("users") || !state["users"].is_array()) return kNone;
    for (const auto& u : state["users"]) {
      if (u.is_object() && u.value("id", "") == id) return u;
    }
    return kNone;
  }

  // What F12 does in the client: the view's newest frame, captioned, to stills/.
  void saveStill() {
    const std::string v = rad_->id();
    const auto it = latest_.find(v);
    if (it == latest_.end()) return problem("no frame of " + v + " to save as a still");
    const ReceivedFrame& f = it->second;
    if (o_.stillCodec == "png" && f.header.codec != protocol::Codec::Png)
      problem("the newest frame of " + v + " is not lossless (codec " +
              std::to_string(static_cast<int>(f.header.codec)) + ")");
    const fs::path dir = o_.outDir;
    std::ifstream in(dir / f.file, std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                          std::istreambuf_iterator<char>());
    DecodedImage img;
    std::string why;
    JpegDecoder jpeg;
    const bool ok = f.header.codec == protocol::Codec::Png
                        ? decodePng(bytes.data(), bytes.size(), img, &why)
                        : jpeg.decode(bytes.data(), bytes.size(), img, &why);
    if (!ok) return problem(f.file + " does not decode: " + why);
    const StillInfo info{.userId = rad_->id(),
                         .userName = rad_->welcome().value("you", json::object()).value("name", ""),
                         .role = rad_->role(),
                         .view = "self",
                         .header = f.header,
                         .chromaSubsampled = img.chromaSubsampled};
    fs::path path;
    if (!client::saveStill(dir / "stills", img, info, &path, &why))
      return problem("the still was not saved: " + why);
    stillOf_[v] = fs::relative(path, dir).string();
    say("  saved " + path.string());
  }

  // The bird's-eye outlines as the client draws them, over a frame letterboxed into the thumb.
  void outlinesInto(SheetCell& cell, const json& state, int thumb) const {
    const double w = o_.width, h = o_.height, k = std::min(thumb / w, thumb / h);
    const Rect rect{static_cast<float>((thumb - w * k) / 2),
                    static_cast<float>((thumb - h * k) / 2), static_cast<float>(w * k),
                    static_cast<float>(h * k)};
    for (const LensOutline& o : lensOutlines(state, w / h, rect)) {
      if (!o.visible) continue;
      for (std::size_t i = 0; i + 1 < o.segments.size(); i += 2) {
        cell.lines.push_back(
            {static_cast<float>(o.segments[i].x), static_cast<float>(o.segments[i].y),
             static_cast<float>(o.segments[i + 1].x), static_cast<float>(o.segments[i + 1].y),
             o.colour.r, o.colour.g, o.colour.b});
      }
      cell.labels.push_back({static_cast<float>(o.anchor.x) + 4, static_cast<float>(o.anchor.y) - 4,
                             o.owner, o.colour.r, o.colour.g, o.colour.b});
    }
  }

  void send(Participant& p, const protocol::Body& m, const std::string& expectError = "") {
    sent_.push_back({&p, p.send(protocol::toJson(m)), protocol::messageTypeName(m),
                     protocol::isContinuous(m), expectError});
  }

  // Reads every connection until each discrete input sent since sent_[first] has its reply (or
  // the step's time runs out; the step then reports what did not settle).
  void awaitReplies(std::size_t first) {
    const auto deadline =
        Clock::now() + std::chrono::milliseconds(static_cast<long>(o_.stepTimeoutS * 1000));
    auto replied = [&] {
      for (std::size_t i = first; i < sent_.size(); ++i) {
        if (!sent_[i].continuous && !sent_[i].who->replies.count(sent_[i].seq)) return false;
      }
      return true;
    };
    while (!gInterrupted && Clock::now() < deadline && !replied()) pumpAll(milliseconds(2));
  }

  // Keeps every connection read while the script waits between inputs.
  void pause(milliseconds d) {
    const auto end = Clock::now() + d;
    while (Clock::now() < end) pumpAll(milliseconds(2));
  }

  bool pumpAll(milliseconds idle) {
    bool any = false;
    for (Participant* p : {rad_.get(), sur_.get(), screen_.get()}) any |= p->pump(milliseconds(0));
    if (!any) std::this_thread::sleep_for(idle);
    return any;
  }

  void frame(Participant& who, const std::vector<std::uint8_t>& data) {
    ++who.framesReceived;
    std::size_t offset = 0;
    std::string why;
    const auto h = protocol::decodeFrameHeader(data.data(), data.size(), &offset, &why);
    if (!h) {
      problem("a frame for " + who.id() + " has a bad header: " + why);
      return;
    }
    if (h->flags & protocol::kFrameFullQuality) who.newestFull[h->viewId] = *h;
    // The screen records, within steps; the users' copies are the same frames.
    if (&who != screen_.get() || current_ == nullptr) return;
    const auto name = viewNames_.find(h->viewId);
    if (name == viewNames_.end()) {
      problem("a frame of unknown view " + std::to_string(h->viewId));
      return;
    }
    std::ostringstream file;
    file << "frames/s" << std::setw(2) << std::setfill('0') << current_->number << "-"
         << name->second << "-" << std::setw(6) << h->frameNumber
         << (h->flags & protocol::kFrameFullQuality ? "" : "-interactive")
         << (h->codec == protocol::Codec::Png ? ".png" : ".jpg");
    std::ofstream(fs::path(o_.outDir) / file.str(), std::ios::binary)
        .write(reinterpret_cast<const char*>(data.data() + offset),
               static_cast<std::streamsize>(data.size() - offset));
    ReceivedFrame& last = latest_[name->second];
    last = {*h, file.str(), Clock::now()};
    lastFrameAt_ = last.at;
    ++current_->frames[name->second];
    current_->frameList.push_back({{"view", name->second},
                                   {"frame", h->frameNumber},
                                   {"full_quality", (h->flags & protocol::kFrameFullQuality) != 0},
                                   {"size", {h->width, h->height}},
                                   {"render_ms", h->renderMs},
                                   {"session_time_us", h->sessionTimeUs},
                                   {"file", file.str()}});
    ++totalFrames_[name->second];
  }

  void runStep(const Step& s) {
    StepRecord rec;
    rec.number = static_cast<int>(steps_.size());
    rec.title = s.title;
    rec.changes = s.changes;
    current_ = &rec;
    const auto start = Clock::now();
    const std::size_t firstSent = sent_.size();
    s.act();
    std::int64_t actorSeq = -1;  // the actor's last input of this step
    for (std::size_t i = firstSent; i < sent_.size(); ++i) {
      if (sent_[i].who == s.actor) actorSeq = sent_[i].seq;
    }
    const auto deadline =
        start + std::chrono::milliseconds(static_cast<long>(o_.stepTimeoutS * 1000));
    auto replied = [&] {
      for (std::size_t i = firstSent; i < sent_.size(); ++i) {
        const Sent& m = sent_[i];
        // Continuous inputs are not acknowledged (frame headers echo them); only errors come back.
        if ((!m.continuous || !m.expectError.empty()) && !m.who->replies.count(m.seq)) return false;
      }
      return true;
    };
    // Settled: every reply is in; each view the step changes came as a full-quality frame that
    // includes the actor's last input, and the screen has it (or a newer one); then no frame came
    // for quietMs (what animates, the trace or a shrinking sub-volume, has stopped) and every
    // view's newest frame is at full quality.
    auto settled = [&] {
      if (!replied()) return false;
      for (const auto& v : s.changes) {
        const auto id = viewId(v);
        if (s.actor) {
          const auto a = s.actor->newestFull.find(id);
          if (a == s.actor->newestFull.end() || a->second.lastInputSeq < actorSeq) return false;
          const auto got = screen_->newestFull.find(id);
          if (got == screen_->newestFull.end() || got->second.frameNumber < a->second.frameNumber)
            return false;
        } else if (!rec.frames.count(v)) {
          return false;
        }
      }
      for (const auto& [v, f] : latest_) {
        if (!(f.header.flags & protocol::kFrameFullQuality)) return false;
      }
      return msSince(std::max(lastFrameAt_, start)) >= o_.quietMs;
    };
    auto connected = [&] { return rad_->open() && sur_->open() && screen_->open(); };
    while (!gInterrupted && connected() && Clock::now() < deadline && !settled())
      pumpAll(milliseconds(2));
    rec.settled = settled();
    if (!connected()) {
      rec.problems.push_back("the server closed a connection (server.log says why)");
      lost_ = true;
    }
    rec.ms = msSince(start);
    for (std::size_t i = firstSent; i < sent_.size(); ++i) {
      const Sent& m = sent_[i];
      const auto r = m.who->replies.find(m.seq);
      const bool refused = r != m.who->replies.end() && r->second.value("type", "") == "error";
      if (refused) {
        const json& e = r->second;
        const bool expected = !m.expectError.empty() &&
                              (m.expectError == "*" || m.expectError == e.value("code", ""));
        rec.errors.push_back({{"user", m.who->id()},
                              {"message_type", m.type},
                              {"code", e.value("code", "")},
                              {"message", e.value("message", "")},
                              {"rule", e.value("rule", "")},
                              {"expected", expected}});
        say("  " + m.who->id() + ": " + m.type + " refused by the server: " + e.value("code", "") +
            ": " + e.value("message", "") + (expected ? " (as the script expects)" : ""));
        if (!expected)
          rec.problems.push_back(m.who->id() + "'s " + m.type +
                                 " was refused: " + e.value("code", ""));
      } else if (!m.expectError.empty() && r != m.who->replies.end()) {
        rec.problems.push_back(m.who->id() + "'s " + m.type +
                               " was accepted, but the script expects a refusal");
      } else if (!m.expectError.empty()) {
        rec.problems.push_back(m.who->id() + "'s " + m.type +
                               " got no error, but the script expects a refusal");
      }
    }
    if (!rec.settled && !lost_) {
      std::ostringstream t;
      t << "did not settle within " << o_.stepTimeoutS << " s (--step-timeout)";
      rec.problems.push_back(gInterrupted ? "interrupted" : t.str());
    }
    for (const auto& v : s.changes) {
      if (!rec.frames.count(v)) rec.problems.push_back("no new frame of " + v);
    }
    for (const auto& v : views_) {
      auto it = latest_.find(v);
      if (it != latest_.end()) rec.shown[v] = it->second.file;
      if (!rec.frames.count(v)) rec.unchanged.insert(v);
    }
    rec.state = screen_->state();
    // A step that saved a still shows it in the saver's column.
    for (const auto& [v, file] : stillOf_) {
      rec.shown[v] = file;
      rec.unchanged.erase(v);
    }
    stillOf_.clear();
    std::ostringstream line;
    line << "step " << rec.number << ": " << rec.title << "  [";
    for (std::size_t i = 0; i < views_.size(); ++i) {
      line << (i ? ", " : "") << views_[i] << " "
           << (rec.frames.count(views_[i]) ? rec.frames[views_[i]] : 0);
    }
    line << " frames, " << std::fixed << std::setprecision(1) << rec.ms / 1000.0 << " s]";
    say(line.str());
    for (const auto& p : rec.problems) say("  PROBLEM: " + p);
    steps_.push_back(std::move(rec));
    current_ = nullptr;
  }

  int finish(const fs::path& dir) {
    // Every frame the screen recorded must decode (what a client would show).
    JpegDecoder decoder;
    int undecodable = 0;
    for (const auto& e : fs::directory_iterator(dir / "frames")) {
      std::ifstream f(e.path(), std::ios::binary | std::ios::ate);
      std::vector<std::uint8_t> bytes(f ? static_cast<std::size_t>(f.tellg()) : 0);
      f.seekg(0);
      f.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
      DecodedImage img;
      std::string why;
      const bool png = e.path().extension() == ".png";
      if (!(png ? decodePng(bytes.data(), bytes.size(), img, &why)
                : decoder.decode(bytes.data(), bytes.size(), img, &why))) {
        ++undecodable;
        say("PROBLEM: " + e.path().string() + " does not decode: " + why);
      }
    }
    SheetLayout layout;
    layout.thumb = o_.thumb;
    layout.columns = static_cast<int>(views_.size());
    layout.rows = static_cast<int>(steps_.size());
    std::vector<SheetRow> rows;
    for (const auto& s : steps_) {
      SheetRow r;
      r.caption = std::to_string(s.number) + "  " + s.title;
      for (const auto& v : views_) {
        auto it = s.shown.find(v);
        SheetCell cell{it == s.shown.end() ? "" : (dir / it->second).string(),
                       s.unchanged.count(v) > 0};
        if (v == "birdseye" && it != s.shown.end()) outlinesInto(cell, s.state, layout.thumb);
        r.cells.push_back(std::move(cell));
      }
      rows.push_back(std::move(r));
    }
    std::string why;
    const fs::path sheet = dir / "contact-sheet.png";
    bool sheetOk = !rows.empty() && writeContactSheet(sheet.string(), layout, views_, rows, &why);
    if (!why.empty()) say((sheetOk ? "note: " : "PROBLEM: ") + why);

    json steps = json::array();
    int problems = undecodable + (sheetOk ? 0 : 1);
    for (const auto& s : steps_) {
      problems += static_cast<int>(s.problems.size());
      json frames = json::object(), unchanged = json::array();
      for (const auto& v : views_) frames[v] = s.frames.count(v) ? s.frames.at(v) : 0;
      for (const auto& v : s.unchanged) unchanged.push_back(v);
      steps.push_back({{"step", s.number},
                       {"title", s.title},
                       {"changes", s.changes},
                       {"settled", s.settled},
                       {"seconds", s.ms / 1000.0},
                       {"frames", frames},
                       {"shown", s.shown},
                       {"unchanged", unchanged},
                       {"errors", s.errors},
                       {"problems", s.problems},
                       {"frame_list", s.frameList}});
    }
    json total = json::object();
    for (const auto& v : views_) {
      total[v] = totalFrames_.count(v) ? totalFrames_.at(v) : 0;
      if (total[v] == 0) {
        ++problems;
        say("PROBLEM: no frame of " + v + " at all");
      }
    }
    const json summary = {{"server", serve_.url()},
                          {"scene", serve_.scene()},
                          {"viewport", {o_.width, o_.height}},
                          {"views", views_},
                          {"steps", steps},
                          {"frames", total},
                          {"undecodable_frames", undecodable},
                          {"contact_sheet",
                           {{"file", sheetOk ? "contact-sheet.png" : ""},
                            {"width", layout.width()},
                            {"height", layout.height()},
                            {"thumb", layout.thumb}}},
                          {"interrupted", gInterrupted.load()},
                          {"problems", problems}};
    std::ofstream(dir / "summary.json") << summary.dump(1) << "\n";

    say("");
    say("frames per view: birdseye " + total["birdseye"].dump() + ", " + rad_->id() + " " +
        total[rad_->id()].dump() + ", " + sur_->id() + " " + total[sur_->id()].dump() +
        " (as received; sNN = step number)");
    say("wrote " + (dir / "frames").string() + "/, " + sheet.string() + " (" +
        std::to_string(layout.width()) + "x" + std::to_string(layout.height()) + "), " +
        (dir / "summary.json").string() + ", " + (dir / "meeting.log").string() + ", " +
        (dir / "server.log").string());
    say(problems == 0 ? "the meeting went as scripted"
                      : std::to_string(problems) + " problem(s), listed above");
    return problems == 0 && !gInterrupted ? 0 : 1;
  }

  std::uint32_t viewId(const std::string& name) const {
    for (const auto& [id, n] : viewNames_) {
      if (n == name) return id;
    }
    return ~0u;
  }

  void problem(const std::string& p) {
    if (current_) current_->problems.push_back(p);
    say("PROBLEM: " + p);
  }
  void say(const std::string& s) {
    out_ << s << std::endl;
    if (log_) log_ << s << std::endl;
  }
  int fatal(
      const std::string& why) {  // the meeting cannot start: a failure like any other (exit 1)
    say("lensroom-meeting: " + why);
    return 1;
  }

  MeetingOptions o_;
  std::ostream& out_;
  std::ofstream log_;
  ServeProcess serve_;
  std::unique_ptr<Participant> rad_, sur_, screen_;
  std::map<std::uint32_t, std::string> viewNames_;
  std::vector<std::string> views_;  // birdseye, radiologist, surgeon (welcome order)
  std::vector<Sent> sent_;
  std::vector<StepRecord> steps_;
  StepRecord* current_ = nullptr;
  std::map<std::string, ReceivedFrame> latest_;
  std::map<std::string, std::string> stillOf_;  // view -> still saved in the running step
  std::map<std::string, int> totalFrames_;
  Clock::time_point lastFrameAt_{};
  bool lost_ = false;  // a connection closed: the rest of the script cannot run
};

}  // namespace

int runMeeting(const MeetingOptions& options, std::ostream& out) {
  struct sigaction sa {};
  sa.sa_handler = onInterrupt;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  Meeting m(options, out);
  return m.run();
}

}  // namespace lensroom::client::meeting
