// The render server under load (./lensroom bench server_load): a real lensroom-serve process on
// loopback, 1..16 clients moving their lenses along a recorded pose path, measured from outside:
// frames per second per client, input-to-frame latency (from the echoed input sequence number),
// bytes per frame, the server's CPU and resident memory (/proc/<pid>), a slow client that stops
// reading, and a static scene (which must cost no renders). A JPEG section times the encoder at
// the quality levels the server uses. Prints tables and writes out/bench/server_load.{csv,json}.
//
// Every client is a client::WsConnection (the GLFW client's own connection) in this process; the
// slow client is a raw socket that completes the handshake and hello, subscribes, then never reads.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <barrier>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bench/server_util.h"
#include "client/tracker.h"
#include "client/ws_connection.h"
#include "protocol/cli.h"
#include "protocol/frame_header.h"
#include "protocol/messages.h"
#include "renderer/core/image.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/jpeg.h"

namespace fs = std::filesystem;
using namespace lensroom;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

namespace {

using bench::connectAs;
using bench::median;
using bench::percentile;
using bench::ProcSample;
using bench::startServe;
using bench::tcpConnect;

// A string member of a server message, "" when it is missing or not a string (through at():
// GCC's -Wnull-dereference flags value() on a const json once it is inlined into main).
std::string textMember(const nlohmann::json& j, const char* key) {
  return j.is_object() && j.contains(key) && j.at(key).is_string() ? j.at(key).get<std::string>()
                                                                   : std::string();
}

struct Options {
  std::vector<int> clients{1, 2, 4, 8, 16};
  double seconds = 10.0;       // moving phase per case
  double staticSeconds = 3.0;  // static phase (after the refine delay)
  int size = 128;              // viewport side of every client
  double poseHz = 30.0;        // pose events per second per client (a display-rate tracker)
  std::string renderer = "gl";
  std::string scene = "scenes/default.json";
  std::string path = "bench/paths/lens-sweep.poses";
  std::string serve;  // lensroom-serve (default: next to this program)
  bool slow = true;
  bool jpeg = true;
};

// ---- one client
// ----------------------------------------------------------------------------------

struct ClientStats {
  int frames = 0, fullFrames = 0;
  std::vector<double> latencyMs;  // per frame that includes a newer input than the last one
  std::vector<double> bytes;
  std::vector<double> renderMs, encodeMs, queueMs;
  int staticFrames = 0;
};

class LoadClient {
 public:
  LoadClient(int port, const std::string& token, int size) {
    conn_ = connectAs(port, token, "load");
    const auto w = waitType("welcome");
    if (!w) throw std::runtime_error("no welcome for token " + token);
    id_ = (*w)["you"]["id"].get<std::string>();
    for (const auto& u : (*w)["state"]["users"]) {
      if (u["id"] == id_ && u.contains("lens")) {
        start_ = {u["lens"]["position"][0].get<double>(), u["lens"]["position"][1].get<double>(),
                  u["lens"]["position"][2].get<double>()};
        const auto q = u.at("lens").at("orientation").get<std::array<double, 4>>();
        orientation_ = glm::dquat(q[0], q[1], q[2], q[3]);
      }
    }
    send(protocol::toJson(protocol::ViewportSet{"self", size, size}, seq_++));
    send(protocol::toJson(protocol::Subscribe{{"self"}}, seq_++));
    // The first frame (dataset upload, shader compile) is not part of the measurement.
    const auto end = Clock::now() + 120s;
    for (;;) {
      if (Clock::now() > end)
        throw std::runtime_error("no first frame for " + id_ + " within 120 s");
      auto m = conn_->receive(500ms);
      if (m && m->binary) break;
    }
  }

  // Moves the lens along `path` (offsets from its start, phase-shifted) for `seconds` at `poseHz`,
  // reading frames.
  void move(const std::vector<client::RecordedPose>& path, double phaseS, double seconds,
            double poseHz) {
    const auto t0 = Clock::now();
    const auto period = std::chrono::duration<double>(1.0 / poseHz);
    auto nextSend = t0;
    const double pathLen = path.back().timeS;
    while (Clock::now() - t0 < std::chrono::duration<double>(seconds)) {
      const auto now = Clock::now();
      if (now >= nextSend) {
        const double t =
            std::fmod(std::chrono::duration<double>(now - t0).count() + phaseS, pathLen);
        const auto& p = poseAt(path, t);
        const std::int64_t seq = seq_++;
        send(protocol::toJson(protocol::LensPose{.position = start_ + glm::dvec3(p.x, p.y, p.z),
                                                 .orientation = orientation_},
                              seq));
        sent_[seq] = Clock::now();
        lastSentSeq_ = seq;
        nextSend += std::chrono::duration_cast<Clock::duration>(period);
      }
      receiveUntil(nextSend, Phase::Moving);
    }
  }
  // Reads until the full-quality frame that includes the last pose arrives (the refine); false
  // when it does not come within `timeout`.
  bool settle(std::chrono::seconds timeout) {
    const auto end = Clock::now() + timeout;
    while (!refined_ && Clock::now() < end)
      receiveUntil(std::min(end, Clock::now() + 100ms), Phase::Settling);
    return refined_;
  }
  // Nothing moves: every frame that arrives now is a render the scene did not need.
  void idle(double seconds) {
    receiveUntil(Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(seconds)),
                 Phase::Static);
  }
  const ClientStats& stats() const { return stats_; }

 private:
  struct Offset {
    double x, y, z;
  };
  static Offset poseAt(const std::vector<client::RecordedPose>& path, double t) {
    auto it = std::lower_bound(path.begin(), path.end(), t,
                               [](const client::RecordedPose& p, double v) { return p.timeS < v; });
    if (it == path.end()) --it;
    return {it->pose.position.x, it->pose.position.y, it->pose.position.z};
  }
  void send(const nlohmann::json& j) { conn_->sendText(j.dump()); }
  std::optional<nlohmann::json> waitType(const std::string& type) {
    const auto end = Clock::now() + 20s;
    while (Clock::now() < end) {
      auto m = conn_->receive(200ms);
      if (!m || m->binary) continue;
      auto j = nlohmann::json::parse(m->text(), nullptr, false);
      if (textMember(j, "type") == type) return j;
    }
    return std::nullopt;
  }
  enum class Phase { Moving, Settling, Static };
  void receiveUntil(Clock::time_point until, Phase phase) {
    for (;;) {
      const auto now = Clock::now();
      if (now >= until) return;
      auto m =
          conn_->receive(std::chrono::duration_cast<std::chrono::milliseconds>(until - now) + 1ms);
      if (!m) continue;
      if (!m->binary) {
        if (std::getenv("LENSROOM_LOAD_DEBUG"))
          std::fprintf(stderr, "%s: %s\n", id_.c_str(), m->text().substr(0, 300).c_str());
        continue;
      }
      std::size_t off = 0;
      auto h = protocol::decodeFrameHeader(m->data.data(), m->data.size(), &off);
      if (!h) continue;
      const auto arrived = Clock::now();
      if (phase == Phase::Static) {
        ++stats_.staticFrames;
        continue;
      }
      if (phase == Phase::Settling) {
        if ((h->flags & protocol::kFrameFullQuality) && h->lastInputSeq >= lastSentSeq_)
          refined_ = true;
        continue;
      }
      ++stats_.frames;
      if (h->flags & protocol::kFrameFullQuality) ++stats_.fullFrames;
      stats_.bytes.push_back(static_cast<double>(m->data.size()));
      stats_.renderMs.push_back(h->renderMs);
      stats_.encodeMs.push_back(h->encodeMs);
      stats_.queueMs.push_back(h->queueMs);
      if (h->lastInputSeq > lastSeenSeq_) {
        lastSeenSeq_ = h->lastInputSeq;
        auto it = sent_.find(h->lastInputSeq);
        if (it != sent_.end()) {
          stats_.latencyMs.push_back(
              std::chrono::duration<double, std::milli>(arrived - it->second).count());
        }
      }
    }
  }

  std::unique_ptr<client::WsConnection> conn_;
  std::string id_;
  glm::dvec3 start_{0.0};
  glm::dquat orientation_{1.0, 0.0, 0.0, 0.0};
  std::int64_t seq_ = 0;
  std::int64_t lastSeenSeq_ = -1;
  std::int64_t lastSentSeq_ = -1;
  bool refined_ = false;
  std::map<std::int64_t, Clock::time_point> sent_;
  ClientStats stats_;
};

// A client that authenticates, subscribes to its view and the bird's-eye view, then never reads
// (its socket buffers fill; the server must drop its frames, not queue them).
class StalledClient {
 public:
  StalledClient(int port, const std::string& token, int size) {
    fd_ = tcpConnect(port);
    if (fd_ < 0) throw std::runtime_error("stalled client could not connect");
    const int small = 4096;
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &small, sizeof(small));
    write(
        "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: Upgrade\r\nUpgrade: websocket\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
        "Sec-WebSocket-Protocol: lensroom.v1\r\n\r\n");
    std::string resp;
    char c;
    while (resp.find("\r\n\r\n") == std::string::npos && ::recv(fd_, &c, 1, 0) == 1)
      resp.push_back(c);
    if (resp.find(" 101 ") == std::string::npos) throw std::runtime_error("stalled client: no 101");
    write(frame(protocol::toJson(protocol::Hello{.token = token}).dump()));
    write(frame(protocol::toJson(protocol::ViewportSet{"self", size, size}).dump()));
    write(frame(protocol::toJson(protocol::Subscribe{{"self", protocol::kBirdseyeView}}).dump()));
  }
  ~StalledClient() {
    if (fd_ >= 0) ::close(fd_);
  }

 private:
  void write(const std::string& s) {
    std::size_t done = 0;
    while (done < s.size()) {
      const ssize_t n = ::send(fd_, s.data() + done, s.size() - done, MSG_NOSIGNAL);
      if (n <= 0) return;
      done += static_cast<std::size_t>(n);
    }
  }
  // A masked client text frame (RFC 6455 section 5.2); these messages are short (< 64 KiB).
  static std::string frame(const std::string& payload) {
    std::string f;
    f.push_back(static_cast<char>(0x81));
    const std::size_t n = payload.size();
    if (n < 126) {
      f.push_back(static_cast<char>(0x80 | n));
    } else {
      f.push_back(static_cast<char>(0x80 | 126));
      f.push_back(static_cast<char>(n >> 8));
      f.push_back(static_cast<char>(n & 0xff));
    }
    const char mask[4] = {0x11, 0x22, 0x33, 0x44};
    f.append(mask, 4);
    for (std::size_t i = 0; i < n; ++i) f.push_back(static_cast<char>(payload[i] ^ mask[i % 4]));
    return f;
  }
  int fd_ = -1;
};

// The stalled client's healthy twin: subscribes to its view and the bird's-eye view like it, but
// reads every frame (a meeting-room screen), so the two cases separate what the bird's-eye view
// costs from what a client that stops reading costs.
class BirdseyeWatcher {
 public:
  BirdseyeWatcher(int port, const std::string& token, int size) {
    conn_ = connectAs(port, token, "watcher");
    send(protocol::toJson(protocol::ViewportSet{"self", size, size}));
    send(protocol::toJson(protocol::Subscribe{{"self", protocol::kBirdseyeView}}));
    reader_ = std::thread([this] {
      std::int64_t birdseyeId = -1;  // from welcome "views"
      while (running_) {
        auto m = conn_->receive(100ms);
        if (!m) continue;
        if (!m->binary) {
          const auto j = nlohmann::json::parse(m->text(), nullptr, false);
          if (textMember(j, "type") == "welcome" && j.contains("views")) {
            for (const auto& v : j.at("views")) {
              if (textMember(v, "name") == "birdseye") birdseyeId = v.value("id", -1);
            }
          }
          continue;
        }
        std::size_t off = 0;
        auto h = protocol::decodeFrameHeader(m->data.data(), m->data.size(), &off);
        if (h && static_cast<std::int64_t>(h->viewId) == birdseyeId) ++birdseyeFrames_;
      }
    });
  }
  ~BirdseyeWatcher() {
    running_ = false;
    reader_.join();
  }
  int birdseyeFrames() const { return birdseyeFrames_; }

 private:
  void send(const nlohmann::json& j) { conn_->sendText(j.dump()); }
  std::unique_ptr<client::WsConnection> conn_;
  std::atomic<bool> running_{true};
  std::atomic<int> birdseyeFrames_{0};
  std::thread reader_;
};

// ---- one case
// ------------------------------------------------------------------------------------

// A fifth client beside the moving ones: none, one that never reads, or one that reads.
enum class Extra { None, Stalled, Watcher };

struct CaseResult {
  std::string name;
  int clients = 0;
  bool stalled = false;
  bool watcher = false;
  double birdseyeFps = 0;  // bird's-eye frames the watcher received per second of moving
  double fpsMean = 0, fpsMin = 0;
  double latP50 = NAN, latP95 = NAN, latP99 = NAN;
  double bytesPerFrame = 0;
  double renderMs = 0, encodeMs = 0, queueMs = 0;
  double fullShare = 0;
  double cpuPercent = 0;  // server CPU during the moving phase (100 = one core)
  double rssStartMb = 0, rssMaxMb = 0, rssEndMb = 0;
  std::vector<ProcSample> series;  // server CPU seconds and RSS every 250 ms
  double settleS = 0;              // from the last pose until every client had its refined frame
  int unrefined = 0;               // clients whose refined frame did not come within 60 s
  int staticFrames = 0;            // frames during the static phase, all clients together
  double staticCpuPercent = 0;
};

CaseResult runCase(const Options& o, const std::vector<client::RecordedPose>& path, int n,
                   Extra extra, const fs::path& work) {
  const bool stalled = extra == Extra::Stalled, watching = extra == Extra::Watcher;
  const int users = n + (extra != Extra::None ? 1 : 0);
  nlohmann::json cfg;
  cfg["listen"] = {{"address", "127.0.0.1"}, {"port", 0}};
  cfg["users"] = nlohmann::json::array();
  std::vector<std::string> tokens;
  for (int i = 0; i < users; ++i) {
    const std::string role = i % 2 == 0 ? "radiologist" : "surgeon";
    tokens.push_back(fmt::format("bench-load-token-{:04d}-{}", i, role));
    cfg["users"].push_back({{"id", fmt::format("u{}", i)},
                            {"name", fmt::format("load {}", i)},
                            {"role", role},
                            {"token", tokens.back()}});
  }
  cfg["limits"] = {{"rate_messages_per_s", 400}, {"rate_burst", 200}};
  const fs::path dir = work / fmt::format("case-{}{}", n,
                                          stalled    ? "-stalled"
                                          : watching ? "-watcher"
                                                     : "");
  fs::create_directories(dir);
  const fs::path config = dir / "config.json";
  std::ofstream(config) << cfg.dump(2);

  const auto server = startServe(o.serve, config, {"--scene", o.scene, "--renderer", o.renderer});
  const int port = server->port();
  std::vector<std::unique_ptr<LoadClient>> clients;
  for (int i = 0; i < n; ++i)
    clients.push_back(
        std::make_unique<LoadClient>(port, tokens[static_cast<std::size_t>(i)], o.size));
  std::unique_ptr<StalledClient> slow;
  if (stalled) slow = std::make_unique<StalledClient>(port, tokens.back(), o.size);
  std::unique_ptr<BirdseyeWatcher> watcher;
  if (watching) watcher = std::make_unique<BirdseyeWatcher>(port, tokens.back(), o.size);

  CaseResult r;
  r.name = fmt::format("{} client{}{}", n, n == 1 ? "" : "s",
                       stalled    ? " + 1 stalled"
                       : watching ? " + 1 bird's-eye watcher"
                                  : "");
  r.clients = n;
  r.stalled = stalled;
  r.watcher = watching;
  const int birdseye0 = watcher ? watcher->birdseyeFrames() : 0;
  const ProcSample s0 = server->sample();
  r.rssStartMb = r.rssMaxMb = s0.rssMb;
  std::atomic<bool> sampling{true};
  std::mutex m;
  std::vector<ProcSample> samples;
  const auto tCase = Clock::now();
  std::thread sampler([&] {
    while (sampling) {
      ProcSample s = server->sample();
      s.tS = std::chrono::duration<double>(Clock::now() - tCase).count();
      {
        std::lock_guard<std::mutex> lock(m);
        samples.push_back(s);
      }
      std::this_thread::sleep_for(250ms);
    }
  });
  // Moving phase, then every client waits for its refined frame, then all idle together.
  std::barrier sync(n + 1);
  std::atomic<int> unrefined{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < n; ++i) {
    threads.emplace_back([&, i] {
      auto& c = *clients[static_cast<std::size_t>(i)];
      c.move(path, 0.37 * i, o.seconds, o.poseHz);
      sync.arrive_and_wait();  // the moving phase ends for everybody at once
      if (!c.settle(60s)) ++unrefined;
      sync.arrive_and_wait();
      c.idle(o.staticSeconds);
    });
  }
  sync.arrive_and_wait();
  const ProcSample sMoved = server->sample();
  if (watcher) r.birdseyeFps = (watcher->birdseyeFrames() - birdseye0) / o.seconds;
  const auto tSettle = Clock::now();
  sync.arrive_and_wait();
  r.settleS = std::chrono::duration<double>(Clock::now() - tSettle).count();
  r.unrefined = unrefined;
  const ProcSample sStatic0 = server->sample();
  const auto tStatic = Clock::now();
  for (auto& t : threads) t.join();
  const ProcSample sEnd = server->sample();
  const double staticWall = std::chrono::duration<double>(Clock::now() - tStatic).count();
  sampling = false;
  sampler.join();

  r.cpuPercent = 100.0 * (sMoved.cpuS - s0.cpuS) / o.seconds;
  r.staticCpuPercent = 100.0 * (sEnd.cpuS - sStatic0.cpuS) / std::max(staticWall, 1e-3);
  for (const auto& s : samples) r.rssMaxMb = std::max(r.rssMaxMb, s.rssMb);
  r.series = samples;
  r.rssEndMb = sEnd.rssMb;

  std::vector<double> fps, lat, bytes, render, encode, queue;
  int frames = 0, full = 0;
  for (const auto& c : clients) {
    const auto& s = c->stats();
    fps.push_back(s.frames / o.seconds);
    lat.insert(lat.end(), s.latencyMs.begin(), s.latencyMs.end());
    bytes.insert(bytes.end(), s.bytes.begin(), s.bytes.end());
    render.insert(render.end(), s.renderMs.begin(), s.renderMs.end());
    encode.insert(encode.end(), s.encodeMs.begin(), s.encodeMs.end());
    queue.insert(queue.end(), s.queueMs.begin(), s.queueMs.end());
    frames += s.frames;
    full += s.fullFrames;
    r.staticFrames += s.staticFrames;
  }
  double sum = 0;
  for (double f : fps) sum += f;
  r.fpsMean = sum / static_cast<double>(fps.size());
  r.fpsMin = *std::min_element(fps.begin(), fps.end());
  r.latP50 = percentile(lat, 50);
  r.latP95 = percentile(lat, 95);
  r.latP99 = percentile(lat, 99);
  r.bytesPerFrame = median(bytes);
  r.renderMs = median(render);
  r.encodeMs = median(encode);
  r.queueMs = median(queue);
  r.fullShare = frames > 0 ? static_cast<double>(full) / frames : 0.0;
  return r;
}

// ---- JPEG at the server's quality levels
// ----------------------------------------------------------

struct JpegRow {
  int size = 0, quality = 0;
  bool subsample = true;
  double encodeMs = 0, bytes = 0, psnr = 0;
};

std::vector<JpegRow> jpegRows(const Options& o) {
  std::vector<JpegRow> rows;
  auto gl = gl::GlRaycaster::createWithContext();
  const Scene scene = loadSceneFile(o.scene);
  server::JpegEncoder enc;
  for (int size : {256, 512}) {
    FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
    snap.viewport = {size, size};
    const Image img = gl->render(snap, RenderSettings{}).image;
    for (bool sub : {true, false}) {
      for (int q : {50, 75, 85, 95}) {
        JpegRow row{size, q, sub};
        std::vector<double> ms;
        std::vector<std::uint8_t> bytes;
        for (int i = 0; i < 15; ++i) {
          const auto t = Clock::now();
          bytes = enc.encode(img, q, sub);
          ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t).count());
        }
        row.encodeMs = median(ms);
        row.bytes = static_cast<double>(bytes.size());
        row.psnr = compareImages(server::decodeJpeg(bytes.data(), bytes.size()), img).rgb.psnr;
        rows.push_back(row);
      }
    }
  }
  return rows;
}

const char* kAbout =
    R"(The render server under load: a real lensroom-serve on loopback, N clients moving their lenses
along a recorded pose path (bench/paths/lens-sweep.poses) at the display rate, measured from
outside: frames/s per client, input-to-frame latency p50/p95/p99 (echoed input seq), bytes per
frame, server CPU and resident memory, a stalled client, a static phase (renders must be zero),
and JPEG encode time and size at the server's quality levels.)";

const char* kFooter =
    R"(Writes out/bench/server_load.csv and .json; exits 1 when a client of a case got no frames or
no latency could be measured.)";

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.serve = (fs::path(argv[0]).parent_path() / "lensroom-serve").string();
  bool noStalled = false, noJpeg = false, quick = false;
  CLI::App app{kAbout, "lensroom-bench-server_load"};
  cli::addVersion(app);
  CLI::Option* clients =
      app.add_option("--clients", o.clients,
                     "client counts, a comma-separated LIST (default 1,2,4,8,16)")
          ->delimiter(',')
          ->check(CLI::Range(1, 1024));
  CLI::Option* seconds =
      app.add_option("--seconds", o.seconds, "moving phase per case, in seconds (default 10)")
          ->check(CLI::PositiveNumber);
  app.add_option("--size", o.size, "viewport side of every client (default 128)")
      ->check(CLI::Range(1, 4096));
  app.add_option("--renderer", o.renderer, "gl (default) or cpu")
      ->check(CLI::IsMember({"gl", "cpu"}));
  app.add_option("--scene", o.scene, "served scene (default scenes/default.json)");
  app.add_flag("--no-stalled", noStalled,
               "skip the stalled-client case and its healthy twin (a client that subscribes to the "
               "bird's-eye view too, and reads)");
  app.add_flag("--no-jpeg", noJpeg, "skip the JPEG table");
  app.add_flag("--quick", quick, "clients 1,4; 4 s per case (--clients and --seconds still win)");
  app.footer(kFooter);
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  o.slow = !noStalled;
  o.jpeg = !noJpeg;
  if (quick) {
    if (clients->count() == 0) o.clients = {1, 4};
    if (seconds->count() == 0) o.seconds = 4;
  }
  try {
    std::ifstream pf(o.path);
    if (!pf) throw std::runtime_error("cannot read the pose path " + o.path);
    std::stringstream text;
    text << pf.rdbuf();
    std::string why;
    auto path = client::parsePoseFile(text.str(), &why);
    if (!path || path->size() < 2) throw std::runtime_error(o.path + ": " + why);

    const fs::path work = fs::temp_directory_path() / fmt::format("lensroom-load-{}", ::getpid());
    fs::create_directories(work);
    std::vector<CaseResult> results;
    for (int n : o.clients) results.push_back(runCase(o, *path, n, Extra::None, work));
    if (o.slow) {
      const int n = std::min(4, *std::max_element(o.clients.begin(), o.clients.end()));
      results.push_back(runCase(o, *path, n, Extra::Watcher, work));
      results.push_back(runCase(o, *path, n, Extra::Stalled, work));
    }
    std::printf(
        "# server_load: %s renderer, scene %s, %dx%d per client, poses at %.0f Hz, %.0f s moving + "
        "%.0f s static per case\n",
        o.renderer.c_str(), o.scene.c_str(), o.size, o.size, o.poseHz, o.seconds, o.staticSeconds);
    std::printf(
        "| case | fps/client mean (min) | latency p50/p95/p99 ms | KiB/frame | render/encode/queue "
        "ms | full-quality share | server CPU %% | RSS start/max/end MiB | refined after s | "
        "static: frames, CPU %% |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
    for (const auto& r : results) {
      std::printf(
          "| %s | %.1f (%.1f) | %.0f / %.0f / %.0f | %.1f | %.1f / %.2f / %.1f | %.2f | %.0f | "
          "%.0f / %.0f / %.0f | %.1f%s | %d, %.1f |\n",
          r.name.c_str(), r.fpsMean, r.fpsMin, r.latP50, r.latP95, r.latP99,
          r.bytesPerFrame / 1024.0, r.renderMs, r.encodeMs, r.queueMs, r.fullShare, r.cpuPercent,
          r.rssStartMb, r.rssMaxMb, r.rssEndMb, r.settleS,
          r.unrefined > 0 ? fmt::format(" ({} never)", r.unrefined).c_str() : "", r.staticFrames,
          r.staticCpuPercent);
    }
    for (const auto& r : results) {
      if (r.watcher)
        std::printf("bird's-eye frames to the watcher (%s): %.1f per second\n", r.name.c_str(),
                    r.birdseyeFps);
    }
    std::vector<JpegRow> jrows;
    if (o.jpeg) {
      jrows = jpegRows(o);
      std::printf(
          "\n# JPEG (libjpeg-turbo) of the default scene's GL frame, median of 15 encodes\n");
      std::printf(
          "| size | quality | chroma | encode ms | KiB | PSNR dB vs raw | MiB/s at 30 fps "
          "|\n|---|---|---|---|---|---|---|\n");
      for (const auto& j : jrows) {
        std::printf("| %dx%d | %d | %s | %.2f | %.1f | %.1f | %.2f |\n", j.size, j.size, j.quality,
                    j.subsample ? "4:2:0" : "4:4:4", j.encodeMs, j.bytes / 1024.0, j.psnr,
                    j.bytes * 30.0 / (1024.0 * 1024.0));
      }
    }
    fs::create_directories("out/bench");
    std::ofstream csv("out/bench/server_load.csv");
    csv << "case,clients,stalled,fps_mean,fps_min,lat_p50_ms,lat_p95_ms,lat_p99_ms,bytes_per_frame,"
           "render_ms,"
           "encode_ms,queue_ms,full_share,cpu_percent,rss_start_mb,rss_max_mb,rss_end_mb,settle_s,"
           "unrefined,static_frames,static_cpu_percent,"
           "watcher,birdseye_fps\n";
    nlohmann::json js;
    js["options"] = {
        {"renderer", o.renderer}, {"scene", o.scene}, {"size", o.size}, {"seconds", o.seconds}};
    for (const auto& r : results) {
      csv << fmt::format(
          "{},{},{},{:.3f},{:.3f},{:.2f},{:.2f},{:.2f},{:.0f},{:.2f},{:.3f},{:.2f},{:.3f},{:.1f},{:"
          ".1f},{:.1f},{:.1f},{:.2f},{},{},{:.2f},{},{:.2f}\n",
          r.name, r.clients, r.stalled, r.fpsMean, r.fpsMin, r.latP50, r.latP95, r.latP99,
          r.bytesPerFrame, r.renderMs, r.encodeMs, r.queueMs, r.fullShare, r.cpuPercent,
          r.rssStartMb, r.rssMaxMb, r.rssEndMb, r.settleS, r.unrefined, r.staticFrames,
          r.staticCpuPercent, r.watcher, r.birdseyeFps);
      js["cases"].push_back(
          {{"case", r.name},
           {"clients", r.clients},
           {"stalled", r.stalled},
           {"watcher", r.watcher},
           {"birdseye_fps", r.birdseyeFps},
           {"fps_mean", r.fpsMean},
           {"fps_min", r.fpsMin},
           {"latency_ms", {r.latP50, r.latP95, r.latP99}},
           {"bytes_per_frame", r.bytesPerFrame},
           {"cpu_percent", r.cpuPercent},
           {"rss_mb", {r.rssStartMb, r.rssMaxMb, r.rssEndMb}},
           {"settle_s", r.settleS},
           {"unrefined", r.unrefined},
           {"static_frames", r.staticFrames},
           {"server_over_time",
            [&] {
              nlohmann::json a = nlohmann::json::array();
              for (const auto& p : r.series)
                a.push_back({{"t_s", p.tS}, {"cpu_s", p.cpuS}, {"rss_mb", p.rssMb}});
              return a;
            }()},
           {"static_cpu_percent", r.staticCpuPercent}});
    }
    for (const auto& j : jrows) {
      js["jpeg"].push_back({{"size", j.size},
                            {"quality", j.quality},
                            {"subsample", j.subsample},
                            {"encode_ms", j.encodeMs},
                            {"bytes", j.bytes},
                            {"psnr", j.psnr}});
    }
    std::ofstream("out/bench/server_load.json") << js.dump(2);
    std::printf("\nwrote out/bench/server_load.csv and out/bench/server_load.json\n");
    std::error_code ec;
    fs::remove_all(work, ec);
    // A case whose clients got no frames, or no latency to measure, is a failure, not a number.
    bool failed = false;
    for (const auto& r : results) {
      if (!(r.fpsMin > 0.0) || std::isnan(r.latP50)) {
        std::fprintf(stderr,
                     "server_load: ERROR: case \"%s\": a client got %.1f frames/s and latency %s\n",
                     r.name.c_str(), r.fpsMin, std::isnan(r.latP50) ? "none" : "measured");
        failed = true;
      }
    }
    if (failed) return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "server_load: %s\n", e.what());
    return 1;
  }
  return 0;
}
