// What each shader variant costs the first time (./lensroom bench shaders): the variants that the
// server's views can reach on a scene (lensroom-serve's reachable set: every view as it stands and
// every user's next steps), built by a GL raycaster with no builder thread and the driver's shader
// cache in a new empty directory, so that every cost is paid here as a new server pays it. Per
// variant:
//   lines   the assembled source (shaders/raycast.glsl, its parts and region blocks),
//   build   glCompileShader + glLinkProgram (the driver's GLSL front end and its IR passes),
//   first   the first frame drawn with it, build excluded (llvmpipe generates the draw's machine
//           code here: LLVM),
//   warm    the same frame drawn again,
//   codegen first - warm: the code generated at the first draw.
// The first frame of each dataset also uploads its textures (marked "+uploads"). Writes
// out/bench/shaders.json.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "protocol/cli.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/config.h"
#include "server/server.h"

using namespace lensroom;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Row {
  std::string key;
  std::string kind;  // "own view" or "bird's-eye, N lenses"
  int regions = 0;
  std::size_t lines = 0;
  double buildMs = 0, firstMs = 0, warmMs = 0;
  bool uploads = false;
  double codegenMs() const { return std::max(0.0, firstMs - warmMs); }
  double totalMs() const { return buildMs + firstMs; }
};

std::string describe(const gl::VariantPlan& p) {
  std::string s = p.numShown > 0 ? fmt::format("bird's-eye, {} lenses", p.numShown) : "own view";
  if (p.focus) s += ", focus";
  if (p.trace) s += ", trace";
  if (p.sculpt) s += ", sculpt";
  if (p.clip) s += ", clip";
  std::set<std::string> modes;
  for (const auto& r : p.regions) {
    if (r.mode == Mode::Slice) modes.insert("slice");
    if (r.mode == Mode::Subvolume) modes.insert(r.chroma ? "chromadepth" : "sub-volume");
    if (r.shade) modes.insert("shaded");
  }
  for (const auto& m : modes) s += ", " + m;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenePath = "scenes/default.json", out = "out/bench";
  int size = 192;
  CLI::App app{
      "The first-time cost of every shader variant a server's views can reach: build, first draw "
      "(llvmpipe generates its code there) and a warm draw, with an empty shader cache",
      "lensroom-bench-shaders"};
  cli::addVersion(app);
  app.add_option("--scene", scenePath, "scene file")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--size", size, "viewport side of every frame")
      ->check(CLI::Range(8, 2048))
      ->capture_default_str();
  app.add_option("--out", out, "where shaders.json goes")->capture_default_str();
  std::string cacheDir;
  app.add_option("--cache-dir", cacheDir,
                 "use and keep this shader cache directory (run twice: the second run is what a "
                 "restarted server pays); default: a new empty one, removed after");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;

  // A new empty cache unless one is named: nothing this process builds was built before.
  const bool keepCache = !cacheDir.empty();
  const fs::path cache =
      keepCache ? fs::path(cacheDir)
                : fs::temp_directory_path() / fmt::format("lensroom-bench-shaders-{}", ::getpid());
  if (!keepCache) fs::remove_all(cache);
  const bool cacheWasEmpty = !fs::exists(cache) || fs::is_empty(cache);
  fs::create_directories(cache);
  gl::useShaderCacheDir(cache.string());

  server::ServerConfig config;
  std::ostringstream tokens;
  server::completeUsers(config, tokens);
  const server::Session session = server::sessionForConfig(
      config, loadSceneFile(scenePath, server::budgetedDatasetLoader(config)));
  std::vector<FrameSnapshot> frames = server::reachableFrames(session, 0);
  gl::GlOptions options;
  options.backgroundBuilds = false;
  auto glr = gl::GlRaycaster::createWithContext(options);
  std::cout << fmt::format("{}: {} reachable frames, {}x{}, {} (shader cache: {}, {})\n", scenePath,
                           frames.size(), size, size, glr->glRenderer(), cache.string(),
                           cacheWasEmpty ? "empty" : "kept from an earlier run");

  std::vector<Row> rows;
  std::set<std::string> seen;
  const auto t0 = std::chrono::steady_clock::now();
  for (FrameSnapshot f : frames) {
    f.viewport = {size, size};
    for (bool full : {true, false}) {
      const RenderSettings s = server::renderSettingsFor(config, full);
      const auto v = glr->variantOf(f, s);
      if (v.key.empty() || !seen.insert(v.key).second) continue;
      Row r;
      r.key = v.key;
      r.kind = describe(v.plan);
      r.regions = static_cast<int>(v.plan.regions.size());
      const std::string& text = gl::variantSource(v.plan).text;
      r.lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
      const auto before = glr->compileStats();
      const RenderResult first = glr->render(f, s);
      const auto after = glr->compileStats();
      r.buildMs = after.ms - before.ms;
      r.firstMs = first.stats.ms - r.buildMs;
      r.uploads = after.uploads > before.uploads;
      r.warmMs = glr->render(f, s).stats.ms;
      rows.push_back(r);
      std::cout << fmt::format(
                       "  variant {:2}: {:5} lines, build {:6.0f} ms, first draw {:6.0f} ms"
                       "{}, warm {:5.0f} ms  {}\n",
                       rows.size(), r.lines, r.buildMs, r.firstMs, r.uploads ? " (+uploads)" : "",
                       r.warmMs, r.kind)
                << std::flush;
    }
  }
  const double wallS = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!keepCache) fs::remove_all(cache);

  std::sort(rows.begin(), rows.end(),
            [](const Row& a, const Row& b) { return a.totalMs() > b.totalMs(); });
  double build = 0, codegen = 0;
  std::map<std::string, std::pair<int, double>> byKind;  // own view / bird's-eye
  for (const Row& r : rows) {
    build += r.buildMs;
    codegen += r.codegenMs();
    auto& k = byKind[r.kind.rfind("bird", 0) == 0 ? "bird's-eye view" : "own view"];
    ++k.first;
    k.second += r.buildMs + r.codegenMs();
  }
  std::cout << fmt::format(
      "\n| variant | regions | lines | build ms | first draw ms | warm ms | codegen ms |\n"
      "|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    std::cout << fmt::format("| {}{} | {} | {} | {:.0f} | {:.0f} | {:.0f} | {:.0f} |\n", r.kind,
                             r.uploads ? " (+uploads)" : "", r.regions, r.lines, r.buildMs,
                             r.firstMs, r.warmMs, r.codegenMs());
  }
  std::cout << fmt::format(
      "\n{} variants in {:.1f} s: build (compile + link) {:.1f} s, code generated at the first "
      "draw {:.1f} s ({:.0f} % of the two)\n",
      rows.size(), wallS, build / 1000, codegen / 1000,
      100 * codegen / std::max(1.0, build + codegen));
  for (const auto& [kind, k] : byKind)
    std::cout << fmt::format("  {}: {} variants, {:.1f} s\n", kind, k.first, k.second / 1000);

  json j = {{"scene", scenePath}, {"size", size},      {"renderer", glr->glRenderer()},
            {"wall_s", wallS},    {"build_ms", build}, {"codegen_ms", codegen}};
  for (const Row& r : rows) {
    j["variants"].push_back({{"key", r.key},
                             {"kind", r.kind},
                             {"regions", r.regions},
                             {"lines", r.lines},
                             {"build_ms", r.buildMs},
                             {"first_draw_ms", r.firstMs},
                             {"warm_ms", r.warmMs},
                             {"codegen_ms", r.codegenMs()},
                             {"uploads", r.uploads}});
  }
  fs::create_directories(out);
  std::ofstream(fs::path(out) / "shaders.json") << j.dump(1) << "\n";
  return rows.empty() ? 1 : 0;
}
