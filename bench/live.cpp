// First frames in a live meeting (./lensroom bench live): a real lensroom-serve on loopback, run
// twice with its shader cache in one new directory (cold: a new server on a new machine; warm:
// the same server restarted). The radiologist goes through the meeting's changes one step at a
// time (modes, chromadepth, trace, sculpt, presets) while the surgeon moves their lens without
// pause and the meeting-room screen watches the bird's-eye view. Per step:
//   first   the time from the step's input to the first frame of the radiologist's view that
//           includes it (any quality, a preview counts: it shows the change),
//   full    the same to the first full-quality GL frame (not a preview),
//   gap     the largest gap between two frames of the surgeon's view and of the bird's-eye view
//           from the step's input until `full` (both change all the time: the surgeon moves),
// and the median frame interval of those two views over the whole run, for comparison.
// A step whose frames do not come within --timeout is an error: the row says so and the program
// exits 1. Writes out/bench/live.json.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bench/server_util.h"
#include "client/ws_connection.h"
#include "protocol/cli.h"
#include "protocol/frame_header.h"
#include "protocol/messages.h"

namespace fs = std::filesystem;
using namespace lensroom;
using bench::Clock;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {

struct Options {
  std::string serve;
  std::string scene = "scenes/default.json";
  int size = 192;
  double timeoutS = 120.0;
  double poseHz = 30.0;
};

double msBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// One connection; frames are sorted by view into arrival times.
struct Conn {
  explicit Conn(std::unique_ptr<client::WsConnection> c) : ws(std::move(c)) {}
  std::unique_ptr<client::WsConnection> ws;
  std::map<std::string, std::uint32_t> viewIds;  // name -> id, from welcome
  std::int64_t seq = 1;
  struct Got {
    protocol::FrameHeader header;
    Clock::time_point at;
  };
  std::vector<Got> frames;
  std::vector<std::string> errors;

  std::int64_t send(const protocol::Body& m) {
    ws->sendText(protocol::toJson(m, seq).dump());
    return seq++;
  }
  void pump() {
    while (auto m = ws->receive(0ms)) {
      if (!m->binary) {
        const json j = json::parse(m->text(), nullptr, false);
        if (!j.is_object()) continue;
        if (j.value("type", "") == "welcome") {
          for (const auto& v : j["views"]) viewIds[v.value("name", "")] = v.value("id", 0u);
        } else if (j.value("type", "") == "error") {
          errors.push_back(j.dump());
        }
        continue;
      }
      std::size_t off = 0;
      if (auto h = protocol::decodeFrameHeader(m->data.data(), m->data.size(), &off))
        frames.push_back({*h, Clock::now()});
    }
  }
};

struct StepRow {
  std::string title;
  double firstMs = NAN, fullMs = NAN;
  // What the server spent drawing and encoding those two frames (their headers): the rest of
  // firstMs and fullMs is waiting.
  double firstRenderMs = NAN, fullRenderMs = NAN;
  int previews = 0;
  double surgeonGapMs = NAN, birdseyeGapMs = NAN;
  double surgeonGapDrawnMs = NAN;  // GL frames the render thread drew within the surgeon's gap
  std::string error;
};

struct RunResult {
  std::string name;
  double startS = 0;  // from exec to listening
  std::vector<StepRow> steps;
  double surgeonIntervalMs = NAN, birdseyeIntervalMs = NAN;
  int renderThreadBuilds = 0;  // variants the server built on its render thread (its log says)
  int slowFirstDraws = 0;      // first draws of a built variant that generated code again there
};

struct Gap {
  double ms = 0;
  Clock::time_point from, to;
};

Gap largestGap(const std::vector<Conn::Got>& frames, std::uint32_t view, Clock::time_point from,
               Clock::time_point to) {
  Clock::time_point last = from;
  Gap gap{0, from, from};
  auto consider = [&](Clock::time_point at) {
    if (msBetween(last, at) > gap.ms) gap = {msBetween(last, at), last, at};
    last = at;
  };
  for (const auto& f : frames) {
    if (f.header.viewId != view || f.at < from) continue;
    if (f.at > to) break;
    consider(f.at);
  }
  consider(to);
  return gap;
}

// What the render thread drew (GL frames, not the preview thread's) that arrived within a gap:
// their render and encode times, from the headers of every connection's frames (each view has
// one subscriber here). A gap much longer than this was waiting, not drawing.
double drawnWithin(const std::vector<const std::vector<Conn::Got>*>& all, const Gap& g) {
  double ms = 0;
  for (const auto* frames : all) {
    for (const auto& f : *frames) {
      if (f.at <= g.from || f.at > g.to || (f.header.flags & protocol::kFramePreview)) continue;
      ms += static_cast<double>(f.header.renderMs) + static_cast<double>(f.header.encodeMs);
    }
  }
  return ms;
}

double medianInterval(const std::vector<Conn::Got>& frames, std::uint32_t view) {
  std::vector<double> d;
  std::optional<Clock::time_point> last;
  for (const auto& f : frames) {
    if (f.header.viewId != view) continue;
    if (last) d.push_back(msBetween(*last, f.at));
    last = f.at;
  }
  return bench::median(d);
}

RunResult run(const Options& o, const std::string& name, const fs::path& dir,
              const fs::path& cacheDir) {
  json cfg;
  cfg["listen"] = {{"address", "127.0.0.1"}, {"port", 0}};
  cfg["users"] = {{{"id", "rad"},
                   {"name", "Radiologist"},
                   {"role", "radiologist"},
                   {"token", "bench-live-radiologist"}},
                  {{"id", "sur"},
                   {"name", "Surgeon"},
                   {"role", "surgeon"},
                   {"token", "bench-live-surgeon-000"}},
                  {{"id", "obs"},
                   {"name", "Screen"},
                   {"role", "observer"},
                   {"token", "bench-live-observer-00"}}};
  cfg["limits"] = {{"rate_messages_per_s", 400}, {"rate_burst", 200}};
  cfg["shader_cache_dir"] = cacheDir.string();
  fs::create_directories(dir);
  std::ofstream(dir / "config.json") << cfg.dump(2);

  RunResult r;
  r.name = name;
  const auto t0 = Clock::now();
  const auto server =
      bench::startServe(o.serve, dir / "config.json", {"--scene", o.scene, "--renderer", "gl"});
  const int port = server->port();
  r.startS = msBetween(t0, Clock::now()) / 1000.0;
  Conn rad(bench::connectAs(port, "bench-live-radiologist", "radiologist"));
  Conn sur(bench::connectAs(port, "bench-live-surgeon-000", "surgeon"));
  Conn obs(bench::connectAs(port, "bench-live-observer-00", "screen"));
  const auto pumpAll = [&] {
    rad.pump();
    sur.pump();
    obs.pump();
  };
  while (rad.viewIds.empty() || sur.viewIds.empty() || obs.viewIds.empty()) pumpAll();
  const std::uint32_t radView = rad.viewIds.at("rad"), surView = sur.viewIds.at("sur"),
                      birdseye = obs.viewIds.at("birdseye");
  for (Conn* c : {&rad, &sur}) {
    c->send(protocol::ViewportSet{"self", o.size, o.size});
    c->send(protocol::TraceSettings{.enabled = false});
  }
  rad.send(protocol::ViewportSet{protocol::kBirdseyeView, o.size, o.size});
  rad.send(protocol::Subscribe{{"self"}});
  sur.send(protocol::Subscribe{{"self"}});
  obs.send(protocol::Subscribe{{protocol::kBirdseyeView}});

  // The surgeon's lens circles its start at the pose rate for the whole run.
  const auto moveStart = Clock::now();
  auto nextPose = moveStart;
  const auto surgeonMoves = [&] {
    const auto now = Clock::now();
    if (now < nextPose) return;
    const double t = std::chrono::duration<double>(now - moveStart).count();
    sur.send(protocol::LensNudge{.translateMm = {2.0 * std::cos(t), 2.0 * std::sin(t), 0.0}});
    nextPose +=
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.poseHz));
  };
  const auto wait = [&](const std::function<bool()>& done, double timeoutS) {
    const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(timeoutS));
    while (!done()) {
      if (Clock::now() > end) return false;
      surgeonMoves();
      pumpAll();
      std::this_thread::sleep_for(1ms);
    }
    return true;
  };

  struct Step {
    std::string title;
    std::vector<protocol::Body> inputs;
  };
  const std::vector<Step> steps = {
      {"first frames (join)", {}},
      {"focus shows a 2D slice", {protocol::SetAssignment{.region = "focus", .mode = "slice"}}},
      {"focus: sub-volume with chromadepth",
       {protocol::SetAssignment{.region = "focus",
                                .mode = "subvolume",
                                .subvolume = std::array<double, 2>{0.2, 0.8},
                                .subvolumeFromHistory = false,
                                .chromadepth = true}}},
      {"trace on",
       {protocol::TraceSettings{.spanS = 3.0, .enabled = true, .wUser = 0.8},
        protocol::LensNudge{.translateMm = {6.0, 0.0, 0.0}}}},
      {"sculpt: save the lens pose",
       {protocol::Sculpt{protocol::Sculpt::Action::Save},
        protocol::LensNudge{.translateMm = {-20.0, 8.0, 0.0}}}},
      {"preset focus-slice", {protocol::SetPreset{.name = "focus-slice"}}},
      {"preset focus-driven-context", {protocol::SetPreset{.name = "focus-driven-context"}}},
      {"preset inner-exploration", {protocol::SetPreset{.name = "inner-exploration"}}},
      {"preset focus-context", {protocol::SetPreset{.name = "focus-context"}}},
  };
  for (const Step& s : steps) {
    StepRow row;
    row.title = s.title;
    const std::size_t radFrom = rad.frames.size();
    std::int64_t seq = -1;
    for (const protocol::Body& m : s.inputs) seq = rad.send(m);
    const auto sent = Clock::now();
    auto firstOf = [&](bool full) -> const Conn::Got* {
      for (std::size_t i = radFrom; i < rad.frames.size(); ++i) {
        const auto& f = rad.frames[i];
        if (f.header.viewId != radView || f.header.lastInputSeq < seq) continue;
        const bool isFull = (f.header.flags & protocol::kFrameFullQuality) &&
                            !(f.header.flags & protocol::kFramePreview);
        if (!full || isFull) return &f;
      }
      return nullptr;
    };
    if (!wait([&] { return firstOf(true) != nullptr; }, o.timeoutS)) {
      row.error = fmt::format("no full-quality frame of the radiologist's view within {:.0f} s",
                              o.timeoutS);
    }
    auto drawnMs = [](const Conn::Got& f) {
      return static_cast<double>(f.header.renderMs) + static_cast<double>(f.header.encodeMs);
    };
    if (const Conn::Got* f = firstOf(false)) {
      row.firstMs = msBetween(sent, f->at);
      row.firstRenderMs = drawnMs(*f);
    }
    std::optional<Clock::time_point> full;
    if (const Conn::Got* f = firstOf(true)) {
      full = f->at;
      row.fullMs = msBetween(sent, f->at);
      row.fullRenderMs = drawnMs(*f);
    }
    const auto until = full.value_or(Clock::now());
    for (std::size_t i = radFrom; i < rad.frames.size(); ++i) {
      if (rad.frames[i].header.viewId == radView &&
          (rad.frames[i].header.flags & protocol::kFramePreview))
        ++row.previews;
    }
    const Gap surGap = largestGap(sur.frames, surView, sent, until);
    row.surgeonGapMs = surGap.ms;
    row.surgeonGapDrawnMs = drawnWithin({&rad.frames, &sur.frames, &obs.frames}, surGap);
    row.birdseyeGapMs = largestGap(obs.frames, birdseye, sent, until).ms;
    if (!row.error.empty())
      std::fprintf(stderr, "live (%s): step \"%s\": %s\n", name.c_str(), s.title.c_str(),
                   row.error.c_str());
    r.steps.push_back(row);
    // Let the step settle for a second: the next step's gaps start from a moving surgeon.
    wait([] { return false; }, 1.0);
  }
  {
    // The server's own word on builds that stopped its render thread after all.
    std::ifstream log(dir / "server.log");
    std::string line;
    while (std::getline(log, line)) {
      r.renderThreadBuilds +=
          line.find("built a shader variant on the render thread") != std::string::npos;
      r.slowFirstDraws += line.find("the first draw of a variant built in the background took") !=
                          std::string::npos;
    }
    std::error_code ec;  // kept beside the table for a look at what the server said
    fs::create_directories("out/bench", ec);
    fs::copy_file(dir / "server.log", fs::path("out/bench") / ("live-" + name + "-server.log"),
                  fs::copy_options::overwrite_existing, ec);
  }
  r.surgeonIntervalMs = medianInterval(sur.frames, surView);
  r.birdseyeIntervalMs = medianInterval(obs.frames, birdseye);
  for (const Conn* c : {&rad, &sur, &obs}) {
    for (const std::string& e : c->errors)
      std::fprintf(stderr, "live (%s): server error: %s\n", name.c_str(), e.c_str());
  }
  return r;
}

const char* kUsage =
    R"(lensroom bench live: first frames in a live meeting: a real lensroom-serve (GL renderer) with its shader cache in a new
directory, run cold and then warm (restarted on the same cache). The radiologist changes modes
and presets step by step while the surgeon moves their lens and the screen watches the bird's-eye
view; per step the time to the first frame that shows the change, to the first full-quality GL
frame, and the largest frame gap of the other two views meanwhile.
Writes out/bench/live.json and each server's log (out/bench/live-cold-server.log, live-warm-server.log);
exits 1 when a step got no frame.)";

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.serve = (fs::path(argv[0]).parent_path() / "lensroom-serve").string();
  CLI::App app{kUsage, "lensroom-bench-live"};
  cli::addVersion(app);
  app.add_option("--scene", o.scene, "served scene");
  app.add_option("--size", o.size, "viewport side of every view")->check(CLI::Range(16, 2048));
  app.add_option("--timeout", o.timeoutS, "seconds per step")->check(CLI::PositiveNumber);
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  const fs::path work = fs::temp_directory_path() / fmt::format("lensroom-live-{}", ::getpid());
  std::vector<RunResult> runs;
  try {
    runs.push_back(run(o, "cold", work / "cold", work / "shader-cache"));
    runs.push_back(run(o, "warm", work / "warm", work / "shader-cache"));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "live: %s\n", e.what());
    return 1;
  }
  bool failed = false;
  json js;
  js["options"] = {{"scene", o.scene}, {"size", o.size}};
  for (const RunResult& r : runs) {
    std::printf("\n# live, %s shader cache: %s, %dx%d views, server listening after %.1f s\n",
                r.name.c_str(), o.scene.c_str(), o.size, o.size, r.startS);
    std::printf(
        "frame interval (median over the run): surgeon's view %.0f ms, bird's-eye view %.0f ms; "
        "variants built on the render thread: %d, slow first draws there: %d\n",
        r.surgeonIntervalMs, r.birdseyeIntervalMs, r.renderThreadBuilds, r.slowFirstDraws);
    std::printf(
        "| step | first frame ms (its render) | full-quality GL frame ms (its render) | previews | "
        "largest gap ms: surgeon (GL frames drawn in it) / bird's-eye |\n");
    std::printf("|---|---|---|---|---|\n");
    json steps = json::array();
    for (const StepRow& s : r.steps) {
      const auto num = [](double v) {
        return std::isnan(v) ? std::string("none") : fmt::format("{:.0f}", v);
      };
      std::printf("| %s | %s (%s) | %s (%s) | %d | %s (%s) / %s |%s\n", s.title.c_str(),
                  num(s.firstMs).c_str(), num(s.firstRenderMs).c_str(), num(s.fullMs).c_str(),
                  num(s.fullRenderMs).c_str(), s.previews, num(s.surgeonGapMs).c_str(),
                  num(s.surgeonGapDrawnMs).c_str(), num(s.birdseyeGapMs).c_str(),
                  s.error.empty() ? "" : (" ERROR: " + s.error).c_str());
      failed |= !s.error.empty() || std::isnan(s.firstMs);
      const auto jnum = [](double v) { return std::isnan(v) ? json(nullptr) : json(v); };
      steps.push_back({{"step", s.title},
                       {"first_ms", jnum(s.firstMs)},
                       {"full_ms", jnum(s.fullMs)},
                       {"first_render_ms", jnum(s.firstRenderMs)},
                       {"full_render_ms", jnum(s.fullRenderMs)},
                       {"previews", s.previews},
                       {"surgeon_gap_ms", jnum(s.surgeonGapMs)},
                       {"surgeon_gap_drawn_ms", jnum(s.surgeonGapDrawnMs)},
                       {"birdseye_gap_ms", jnum(s.birdseyeGapMs)},
                       {"error", s.error}});
    }
    js["runs"].push_back({{"cache", r.name},
                          {"start_s", r.startS},
                          {"render_thread_builds", r.renderThreadBuilds},
                          {"slow_first_draws", r.slowFirstDraws},
                          {"surgeon_interval_ms", r.surgeonIntervalMs},
                          {"birdseye_interval_ms", r.birdseyeIntervalMs},
                          {"steps", steps}});
  }
  fs::create_directories("out/bench");
  std::ofstream("out/bench/live.json") << js.dump(2);
  std::printf("\nwrote out/bench/live.json\n");
  std::error_code ec;
  fs::remove_all(work, ec);
  return failed ? 1 : 0;
}
