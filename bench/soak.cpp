// The server over a long session (./lensroom bench soak): a real lensroom-serve on loopback,
// 8 clients moving their lenses, a bird's-eye watcher, and a client that reconnects every minute,
// for 30 minutes (--minutes). Every --sample-s it reads the server's own /metrics and the
// clients' measurements: resident memory, input-to-frame latency (p99 over the interval, from the
// echoed input sequence number), frames per second, errors and reconnects. At the end it says
// whether memory, latency and errors stayed flat, and exits 1 when they did not (or when a client
// got no frames: a row with nothing in it is an error, not a number). Writes
// out/bench/soak.{csv,json}.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bench/server_util.h"
#include "protocol/cli.h"
#include "protocol/frame_header.h"
#include "protocol/messages.h"

namespace fs = std::filesystem;
using namespace lensroom;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {

const char* kUsage =
    "The server over a long session: 8 moving clients, a bird's-eye watcher and a client that "
    "reconnects every minute; memory, p99 input-to-frame latency and errors sampled from the "
    "server's /metrics and the clients, which must stay flat.";

struct Options {
  std::string serve;
  std::string scene;  // "": the server's default
  double minutes = 30;
  int clients = 8;
  int size = 128;
  double sampleS = 10;
  double reconnectS = 60;
  std::string renderer = "gl";
};

// What the clients saw in the current interval (guarded by mutex).
struct Interval {
  std::vector<double> latencyMs;
  std::uint64_t frames = 0, errors = 0, reconnects = 0, reconnectFailures = 0;
  std::vector<std::string> errorTexts;
};

std::mutex gMutex;
Interval gNow;
std::atomic<bool> gStop{false};

// One GET on the server's port; the body ("" on failure).
std::string httpGet(int port, const std::string& path) {
  const int fd = bench::tcpConnect(port);
  if (fd < 0) return "";
  const std::string req =
      "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  if (::send(fd, req.data(), req.size(), MSG_NOSIGNAL) < 0) {
    ::close(fd);
    return "";
  }
  std::string out;
  char buf[65536];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof(buf), 0)) > 0;)
    out.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  const auto body = out.find("\r\n\r\n");
  return body == std::string::npos ? "" : out.substr(body + 4);
}

double metric(const std::string& text, const std::string& series) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
  }
  return NAN;
}

// Takes every message waiting; frames count, and the ones that echo a new seq give a latency.
void drain(client::WsConnection& c, std::map<std::int64_t, Clock::time_point>& sentAt,
           std::int64_t& lastSeen, std::uint64_t* frames) {
  while (auto m = c.receive(0ms)) {
    if (!m->binary) {
      const json j = json::parse(m->text(), nullptr, false);
      if (j.is_object() && j.value("type", "") == "error") {
        std::lock_guard<std::mutex> lock(gMutex);
        ++gNow.errors;
        if (gNow.errorTexts.size() < 5) gNow.errorTexts.push_back(m->text().substr(0, 200));
      }
      continue;
    }
    std::size_t off = 0;
    const auto h = protocol::decodeFrameHeader(m->data.data(), m->data.size(), &off);
    if (!h) continue;
    if (frames) ++*frames;
    std::lock_guard<std::mutex> lock(gMutex);
    ++gNow.frames;
    if (h->lastInputSeq > lastSeen) {
      lastSeen = h->lastInputSeq;
      const auto it = sentAt.find(h->lastInputSeq);
      if (it != sentAt.end())
        gNow.latencyMs.push_back(
            std::chrono::duration<double, std::milli>(Clock::now() - it->second).count());
      sentAt.erase(sentAt.begin(), sentAt.upper_bound(h->lastInputSeq));
    }
  }
}

void setUp(client::WsConnection& c, const std::string& view, int size) {
  c.sendText(protocol::toJson(protocol::ViewportSet{view, size, size}).dump());
  c.sendText(protocol::toJson(protocol::Subscribe{{view}}).dump());
}

// A moving client: small nudges at 20 per second, swinging back and forth.
void mover(int port, const std::string& token, const std::string& name, int size) {
  auto c = bench::connectAs(port, token, name);
  setUp(*c, "self", size);
  std::map<std::int64_t, Clock::time_point> sentAt;
  std::int64_t seq = 0, lastSeen = -1;
  for (int i = 0; !gStop.load(); ++i) {
    const double dx = ((i / 40) % 2 == 0 ? 0.5 : -0.5);
    json m = protocol::toJson(protocol::LensNudge{.translateMm = glm::dvec3(dx, 0.0, 0.0)});
    m["seq"] = ++seq;
    sentAt[seq] = Clock::now();
    c->sendText(m.dump());
    drain(*c, sentAt, lastSeen, nullptr);
    std::this_thread::sleep_for(50ms);
  }
}

void watcher(int port, const std::string& token, int size) {
  auto c = bench::connectAs(port, token, "watcher");
  c->sendText(protocol::toJson(protocol::Subscribe{{"birdseye"}}).dump());
  (void)size;
  std::map<std::int64_t, Clock::time_point> none;
  std::int64_t lastSeen = -1;
  while (!gStop.load()) {
    drain(*c, none, lastSeen, nullptr);
    std::this_thread::sleep_for(20ms);
  }
}

// Connects, moves for a while, drops the connection, and again every `everyS`.
void reconnector(int port, const std::string& token, int size, double everyS) {
  while (!gStop.load()) {
    std::uint64_t frames = 0;
    try {
      auto c = bench::connectAs(port, token, "reconnector");
      setUp(*c, "self", size);
      std::map<std::int64_t, Clock::time_point> sentAt;
      std::int64_t lastSeen = -1;
      const auto until = Clock::now() + std::chrono::duration<double>(everyS);
      while (!gStop.load() && Clock::now() < until) {
        drain(*c, sentAt, lastSeen, &frames);
        std::this_thread::sleep_for(50ms);
      }
      c->close();
    } catch (const std::exception&) {
    }
    std::lock_guard<std::mutex> lock(gMutex);
    ++(frames > 0 ? gNow.reconnects : gNow.reconnectFailures);
  }
}

struct Row {
  double tS = 0, rssMb = 0, p99Ms = NAN, fps = 0;
  std::uint64_t errors = 0, reconnects = 0, reconnectFailures = 0, refusals = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.serve = (fs::path(argv[0]).parent_path() / "lensroom-serve").string();
  CLI::App app{kUsage, "lensroom-bench-soak"};
  cli::addVersion(app);
  app.add_option("--minutes", o.minutes, "length of the run (default 30)")
      ->check(CLI::Range(0.2, 24.0 * 60));
  app.add_option("--clients", o.clients, "moving clients (default 8)")->check(CLI::Range(1, 30));
  app.add_option("--size", o.size, "viewport side of every view (default 128)")
      ->check(CLI::Range(16, 1024));
  app.add_option("--sample-s", o.sampleS, "seconds between samples (default 10)")
      ->check(CLI::Range(1.0, 600.0));
  app.add_option("--reconnect-s", o.reconnectS, "the reconnecting client's period (default 60)")
      ->check(CLI::Range(1.0, 3600.0));
  app.add_option("--renderer", o.renderer, "gl (default) or cpu")
      ->check(CLI::IsMember({"gl", "cpu"}));
  app.add_option("--scene", o.scene, "served scene (default: the server's default)");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;

  const fs::path work = fs::temp_directory_path() / fmt::format("lensroom-soak-{}", ::getpid());
  fs::create_directories(work);
  json users = json::array();
  for (int i = 0; i < o.clients; ++i)
    users.push_back({{"id", fmt::format("c{}", i)},
                     {"role", "surgeon"},
                     {"token", fmt::format("soak-token-mover-{:04}", i)}});
  users.push_back({{"id", "again"}, {"role", "surgeon"}, {"token", "soak-token-reconnect"}});
  users.push_back({{"id", "watch"}, {"role", "observer"}, {"token", "soak-token-watcher-0"}});
  json cfg = {{"users", users},
              {"renderer", o.renderer},
              {"shader_cache_dir", (work / "shader-cache").string()},
              {"limits", {{"max_viewport_pixels", 1 << 20}}}};
  if (!o.scene.empty()) cfg["scene"] = fs::absolute(o.scene).string();
  std::ofstream(work / "config.json") << cfg.dump(1);

  std::unique_ptr<test::ServerProcess> srv;
  try {
    srv = bench::startServe(o.serve, work / "config.json", {});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "soak: %s\n", e.what());
    return 1;
  }
  const int port = srv->port();
  std::vector<std::thread> threads;
  for (int i = 0; i < o.clients; ++i) {
    threads.emplace_back([&, i] {
      try {
        mover(port, fmt::format("soak-token-mover-{:04}", i), fmt::format("c{}", i), o.size);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "soak: mover %d: %s\n", i, e.what());
      }
    });
  }
  threads.emplace_back([&] {
    try {
      watcher(port, "soak-token-watcher-0", o.size);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "soak: watcher: %s\n", e.what());
    }
  });
  threads.emplace_back([&] { reconnector(port, "soak-token-reconnect", o.size, o.reconnectS); });

  std::printf(
      "# soak: %d moving clients, a bird's-eye watcher, a reconnect every %.0f s, %.1f "
      "min, %dx%d views, renderer %s\n",
      o.clients, o.reconnectS, o.minutes, o.size, o.size, o.renderer.c_str());
  std::printf(
      "| t s | resident MB | p99 input-to-frame ms | frames/s | errors | reconnects | "
      "refusals (server) |\n|---|---|---|---|---|---|---|\n");
  std::vector<Row> rows;
  const auto start = Clock::now();
  const Clock::time_point end = start + std::chrono::duration_cast<Clock::duration>(
                                            std::chrono::duration<double>(o.minutes * 60.0));
  auto next = start;
  while (Clock::now() < end) {
    next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.sampleS));
    std::this_thread::sleep_until(std::min(next, end));
    Interval iv;
    {
      std::lock_guard<std::mutex> lock(gMutex);
      iv = std::exchange(gNow, Interval{});
    }
    const std::string m = httpGet(port, "/metrics");
    Row r;
    r.tS = std::chrono::duration<double>(Clock::now() - start).count();
    r.rssMb = metric(m, "lensroom_resident_memory_bytes") / (1024.0 * 1024.0);
    r.p99Ms = bench::percentile(iv.latencyMs, 99.0);
    r.fps = static_cast<double>(iv.frames) / o.sampleS;
    r.errors = iv.errors;
    r.reconnects = iv.reconnects;
    r.reconnectFailures = iv.reconnectFailures;
    double refusals = 0;
    std::istringstream in(m);
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("lensroom_refusals_total{", 0) == 0)
        refusals += std::stod(line.substr(line.rfind(' ') + 1));
    }
    r.refusals = static_cast<std::uint64_t>(refusals);
    rows.push_back(r);
    std::printf("| %.0f | %.1f | %.0f | %.1f | %llu | %llu%s | %llu |\n", r.tS, r.rssMb, r.p99Ms,
                r.fps, static_cast<unsigned long long>(r.errors),
                static_cast<unsigned long long>(r.reconnects),
                r.reconnectFailures ? fmt::format(" ({} failed)", r.reconnectFailures).c_str() : "",
                static_cast<unsigned long long>(r.refusals));
    for (const auto& e : iv.errorTexts) std::printf("  error: %s\n", e.c_str());
    std::fflush(stdout);
  }
  gStop = true;
  for (auto& t : threads) t.join();
  srv->stop(30s);

  // Flat: after the first third (warm-up: shader variants, caches), memory grows by less than
  // 10 % + 16 MB, the p99 latency of the last third is within 2x of the middle third's, no errors,
  // no failed reconnect, and every interval had frames and latencies.
  std::vector<std::string> problems;
  if (rows.size() < 3) problems.push_back("fewer than three samples: run longer");
  for (const Row& r : rows) {
    if (r.fps <= 0 || std::isnan(r.p99Ms))
      problems.push_back(
          fmt::format("no frames or no latency in the interval ending at {:.0f} s", r.tS));
    if (r.errors > 0) problems.push_back(fmt::format("{} errors by {:.0f} s", r.errors, r.tS));
    if (r.reconnectFailures > 0)
      problems.push_back(
          fmt::format("{} reconnects got no frame by {:.0f} s", r.reconnectFailures, r.tS));
  }
  if (rows.size() >= 3) {
    const std::size_t third = rows.size() / 3;
    const double rssAfterWarm = rows[third].rssMb, rssEnd = rows.back().rssMb;
    if (rssEnd > rssAfterWarm * 1.10 + 16.0)
      problems.push_back(
          fmt::format("resident memory grew from {:.1f} to {:.1f} MB", rssAfterWarm, rssEnd));
    auto p99Of = [&](std::size_t from, std::size_t to) {
      std::vector<double> v;
      for (std::size_t i = from; i < to; ++i) v.push_back(rows[i].p99Ms);
      return bench::median(v);
    };
    const double mid = p99Of(third, 2 * third), last = p99Of(2 * third, rows.size());
    if (last > 2.0 * mid)
      problems.push_back(fmt::format("p99 latency rose from {:.0f} to {:.0f} ms", mid, last));
    std::printf(
        "\nafter warm-up: resident %.1f -> %.1f MB; median p99 latency %.0f ms (middle "
        "third) -> %.0f ms (last third)\n",
        rssAfterWarm, rssEnd, mid, last);
  }
  const fs::path out = fs::path("out/bench");
  fs::create_directories(out);
  std::ofstream csv(out / "soak.csv");
  csv << "t_s,resident_mb,p99_ms,fps,errors,reconnects,reconnect_failures,refusals\n";
  json js = json::array();
  for (const Row& r : rows) {
    csv << fmt::format("{:.1f},{:.2f},{:.1f},{:.2f},{},{},{},{}\n", r.tS, r.rssMb, r.p99Ms, r.fps,
                       r.errors, r.reconnects, r.reconnectFailures, r.refusals);
    js.push_back({{"t_s", r.tS},
                  {"resident_mb", r.rssMb},
                  {"p99_ms", std::isnan(r.p99Ms) ? json() : json(r.p99Ms)},
                  {"fps", r.fps},
                  {"errors", r.errors},
                  {"reconnects", r.reconnects}});
  }
  std::ofstream(out / "soak.json") << json{{"rows", js}, {"problems", problems}}.dump(1);
  std::error_code ec;
  fs::remove_all(work, ec);
  if (problems.empty()) {
    std::printf("soak: flat (memory, latency, errors); wrote out/bench/soak.csv\n");
    return 0;
  }
  for (const auto& p : problems) std::printf("soak: NOT FLAT: %s\n", p.c_str());
  return 1;
}
