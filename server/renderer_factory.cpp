// The renderer a server makes on its render thread, its frame settings, and the frames its views
// can reach (prefetched at the first idle moment, or built into a shader cache ahead of time).
#include <condition_variable>
#include <iostream>
#include <mutex>

#include "renderer/core/presets.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/log.h"
#include "server/server.h"

namespace lensroom::server {

using Clock = std::chrono::steady_clock;

RendererFactory rendererFactoryFor(const ServerConfig& c) {
  const std::string which = c.renderer;
  gl::GlOptions options;
  options.backgroundBuilds = c.backgroundBuilds;
  // prepare() never waits: the render loop gives a building variant its time while it draws the
  // other views (render_loop.cpp, kBuildWait).
  return [which, options]() -> std::unique_ptr<Renderer> {
    if (which == "gl") {
      try {
        return gl::GlRaycaster::createWithContext(options);
      } catch (const std::exception& e) {
        logger().warn("GL renderer unavailable ({}); using the CPU reference", e.what());
      }
    }
    return std::make_unique<ReferenceRenderer>();
  };
}

RenderSettings renderSettingsFor(const ServerConfig& c, bool fullQuality) {
  RenderSettings s;
  s.step = fullQuality ? c.step : c.step * c.interactiveStepFactor;
  s.resolutionScale = fullQuality ? 1.0 : c.interactiveScale;
  s.threads = c.renderThreads;
  return s;
}

std::vector<FrameSnapshot> nextFrames(const Session& session, const std::string& userId, TimeUs t) {
  std::vector<protocol::Body> steps;
  for (const PresetInfo& p : presetList()) steps.push_back(protocol::SetPreset{.name = p.name});
  for (const char* region : {"focus", "context"}) {
    for (const std::string& mode : protocol::modeNames())
      steps.push_back(protocol::SetAssignment{.region = region, .mode = mode});
  }
  for (bool on : {true, false}) steps.push_back(protocol::TraceSettings{.enabled = on});
  steps.push_back(protocol::Sculpt{protocol::Sculpt::Action::Save});
  steps.push_back(protocol::Sculpt{protocol::Sculpt::Action::Clear});
  std::vector<FrameSnapshot> frames;
  for (const protocol::Body& step : steps) {
    Session trial = session;
    const ApplyResult r = trial.apply(userId, step, t);
    if (r.error) continue;  // a role that may not, or a step that changes nothing here
    for (ViewId v : r.dirtyViews) frames.push_back(trial.snapshot(v, t));
  }
  return frames;
}

std::vector<FrameSnapshot> reachableFrames(const Session& session, TimeUs t) {
  std::vector<FrameSnapshot> frames;
  for (ViewId v : session.viewIds()) frames.push_back(session.snapshot(v, t));
  for (const SessionUser& u : session.users()) {
    if (!session.viewOfUser(u.id)) continue;
    for (FrameSnapshot& f : nextFrames(session, u.id, t)) frames.push_back(std::move(f));
  }
  return frames;
}

int warmShaderCache(const ServerConfig& c, Scene scene, std::ostream& log) {
  if (!c.shaderCacheDir.empty()) gl::useShaderCacheDir(c.shaderCacheDir);
  const Session session = sessionForConfig(c, std::move(scene));
  gl::GlOptions options;
  options.backgroundBuilds = true;
  const auto start = Clock::now();
  auto glr = gl::GlRaycaster::createWithContext(options);
  std::mutex m;
  std::condition_variable cv;
  int built = 0;
  glr->setOnBuilt([&] {
    std::lock_guard<std::mutex> lock(m);
    ++built;
    cv.notify_all();
  });
  for (const FrameSnapshot& f : reachableFrames(session, 0)) {
    for (bool full : {false, true}) glr->prefetch(f, renderSettingsFor(c, full));
  }
  std::unique_lock<std::mutex> lock(m);
  while (glr->buildsPending() > 0) cv.wait_for(lock, std::chrono::milliseconds(100));
  log << "built " << built << " shader variants in "
      << std::chrono::duration<double>(Clock::now() - start).count() << " s ("
      << (c.shaderCacheDir.empty() ? std::string("the driver's default cache") : c.shaderCacheDir)
      << ", " << glr->glRenderer() << ")\n";
  return 0;
}

}  // namespace lensroom::server
