// lensroom render SCENE.json --out OUT.png: renders one frame of a scene file with a chosen
// backend.
#include <fmt/core.h>

#include <cmath>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "protocol/cli.h"
#include "renderer/core/io/image_file.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"

using namespace lensroom;

namespace {

// The backends this tool can render with. Adding one is adding a row.
struct Backend {
  const char* name;
  const char* description;
  std::function<std::unique_ptr<Renderer>()> make;
};

const std::vector<Backend>& backends() {
  static const std::vector<Backend> table = {
      {"cpu", "CPU reference raycaster (double precision, exact regions)",
       [] { return std::make_unique<ReferenceRenderer>(); }},
      {"gl", "GL raycaster on headless EGL (renderer/gl; llvmpipe where no GPU exists)",
       []() -> std::unique_ptr<Renderer> { return gl::GlRaycaster::createWithContext(); }},
  };
  return table;
}

bool parseSize(const std::string& s, int* w, int* h) {
  const auto x = s.find('x');
  if (x == std::string::npos) return false;
  try {
    std::size_t a = 0, b = 0;
    *w = std::stoi(s.substr(0, x), &a);
    *h = std::stoi(s.substr(x + 1), &b);
    return a == x && b == s.size() - x - 1 && *w >= 1 && *h >= 1 && *w <= 16384 && *h <= 16384;
  } catch (const std::exception&) {
    return false;
  }
}

nlohmann::json num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Render one frame of a scene file", "lensroom-render"};
  cli::addVersion(app);
  std::string scenePath, out, size, backendName = "cpu", user, saveScene;
  double step = 0.5, earlyTermination = 0.999;
  int threads = 0, repeat = 1;
  std::optional<std::int64_t> timeUs;
  bool json = false;
  std::vector<std::string> names;
  for (const auto& b : backends()) names.push_back(b.name);
  app.add_option("SCENE", scenePath, "scene file (docs/scene-format.md)")->required();
  app.add_option("--out", out, "image to write (PNG)")->required();
  app.add_option("--backend", backendName, "renderer")->check(CLI::IsMember(names));
  app.add_option("--size", size, "image size WxH (default: the scene's viewport)");
  app.add_option("--step", step, "step in voxels of the finest dataset")
      ->check(CLI::PositiveNumber);
  app.add_option("--early-termination", earlyTermination, "stop a ray at this opacity (>1: never)");
  app.add_option("--threads", threads, "render threads (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--user", user, "whose view (default: the first user)");
  app.add_option("--time-us", timeUs, "session time to render (default: the scene's now_us)");
  app.add_option("--save-scene", saveScene, "also write the fully resolved scene here");
  app.add_option(
         "--repeat", repeat,
         "render the frame this many times (first_ms: the first, a cold start; ms: the last)")
      ->check(CLI::Range(1, 1000));
  app.add_flag("--json", json, "print one JSON object");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  try {
    const Scene scene = loadSceneFile(scenePath);
    FrameSnapshot snap = makeSnapshot(scene, user.empty() ? scene.users.front().id : user);
    if (scene.findUser(snap.userId) == nullptr) {
      fmt::print(stderr, "lensroom render: unknown user \"{}\"\n", snap.userId);
      return cli::kUsage;
    }
    if (timeUs) snap.timeUs = *timeUs;
    if (!size.empty() && !parseSize(size, &snap.viewport.width, &snap.viewport.height)) {
      fmt::print(stderr, "lensroom render: --size must be WxH (e.g. 256x256), got \"{}\"\n", size);
      return cli::kUsage;
    }
    RenderSettings settings;
    settings.step = step;
    settings.earlyTermination = earlyTermination;
    settings.threads = threads;
    std::unique_ptr<Renderer> renderer;
    for (const auto& b : backends()) {
      if (backendName == b.name) renderer = b.make();
    }
    RenderResult r = renderer->render(snap, settings);
    const double firstMs = r.stats.ms;
    for (int i = 1; i < repeat; ++i) r = renderer->render(snap, settings);
    writeImage(out, r.image);
    if (!saveScene.empty()) saveSceneFile(saveScene, scene);
    if (json) {
      nlohmann::json j = {
          {"backend", renderer->name()}, {"scene", scenePath},         {"out", out},
          {"width", r.stats.width},      {"height", r.stats.height},   {"ms", r.stats.ms},
          {"first_ms", firstMs},         {"samples", r.stats.samples}, {"step", step},
          {"time_us", snap.timeUs}};
      if (const auto* g = dynamic_cast<const gl::GlRaycaster*>(renderer.get())) {
        j["gl_renderer"] = g->glRenderer();
        j["programs_built"] = g->compileStats().programs;
        j["program_build_ms"] = g->compileStats().ms;
      }
      if (r.depth.valid) {
        j["depth_tool"] = {{"context_depth_mm", num(r.depth.contextDepthMm)},
                           {"lens_start", num(r.depth.lensStart)},
                           {"lens_end", num(r.depth.lensEnd)},
                           {"lens_fraction", num(r.depth.lensFraction)},
                           {"subvolume_start", num(r.depth.subvolumeStart)},
                           {"subvolume_end", num(r.depth.subvolumeEnd)}};
      } else {
        j["depth_tool"] = nullptr;
      }
      fmt::print("{}\n", j.dump());
    } else {
      fmt::print("rendered {} ({}x{}, backend {}, step {}) in {:.0f} ms, {} samples -> {}\n",
                 scenePath, r.stats.width, r.stats.height, renderer->name(), step, r.stats.ms,
                 r.stats.samples, out);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom render: {}\n", e.what());
    return cli::kFailure;
  }
  return cli::kOk;
}
