// The render server's construction, start and stop, and what it reports (stats). The service
// thread is in service.cpp, the render and preview threads in render_loop.cpp, and the renderer
// the server makes and the frames it prefetches in renderer_factory.cpp.
#include "server/server.h"

#include <future>
#include <set>
#include <stdexcept>

#include <libwebsockets.h>

#include "renderer/core/io/load.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/tls.h"

namespace lensroom::server {

using Clock = std::chrono::steady_clock;

void checkMemoryBudget(const ServerConfig& c, const Scene& scene) {
  // Every buffer a frame holds, each frame once (datasets may share one).
  std::size_t bytes = 0;
  std::set<const Volume*> counted;
  for (const auto& d : scene.datasets) {
    for (const auto& f : d.frames)
      if (counted.insert(f.get()).second) bytes += heldBytes(*f);
  }
  if (bytes > c.memoryBudgetMb * 1024 * 1024) {
    throw ConfigError("/memory_budget_mb: the scene's volumes take " +
                      std::to_string((bytes + (1 << 20) - 1) >> 20) +
                      " MiB, over memory_budget_mb " + std::to_string(c.memoryBudgetMb));
  }
}

DatasetLoader budgetedDatasetLoader(const ServerConfig& c) {
  auto budget = std::make_shared<MemoryBudget>(
      c.memoryBudgetMb * 1024 * 1024, "memory_budget_mb " + std::to_string(c.memoryBudgetMb));
  return [budget](const std::filesystem::path& path, const LoadOptions& options) {
    return budget->load(path, options).frames;
  };
}

Session sessionForConfig(const ServerConfig& c, Scene scene) {
  return Session(std::move(scene), sessionUsers(c), AuthorityTable::withOverrides(c.authorityRules),
                 c.sessionLimits);
}

RenderServer::RenderServer(ServerConfig config, Scene scene, RendererFactory factory,
                           InputObserver observer)
    : RenderServer(config, sessionForConfig(config, std::move(scene)), 0, std::move(factory),
                   std::move(observer)) {}

RenderServer::RenderServer(ServerConfig config, Session session, TimeUs startUs,
                           RendererFactory factory, InputObserver observer)
    : config_(std::move(config)),
      factory_(std::move(factory)),
      observer_(std::move(observer)),
      epoch_(Clock::now()),
      startUs_(startUs),
      shared_(std::move(session),
              SchedulerConfig{static_cast<TimeUs>(config_.refineDelayMs) * 1000,
                              static_cast<TimeUs>(1e6 / config_.animationFps)}) {
  shared_.session.resetPresence(startUs_);
}

RenderServer::~RenderServer() {
  stop();
}

TimeUs RenderServer::sessionNow() const {
  return startUs_ +
         std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - epoch_).count();
}
RenderSettings RenderServer::renderSettings(bool fullQuality) const {
  return renderSettingsFor(config_, fullQuality);
}
void RenderServer::start() {
  if (started_) return;
  checkTlsFiles(config_);  // a ConfigError naming /tls/cert or /tls/key, before lws sees them
  checkMemoryBudget(config_, shared_.session.scene());  // no other thread runs yet: no lock needed
  if (!config_.shaderCacheDir.empty()) {
    try {
      gl::useShaderCacheDir(config_.shaderCacheDir);  // before the render thread opens EGL
    } catch (const gl::EglError& e) {
      throw ConfigError(std::string("/shader_cache_dir: ") + e.what());
    }
  }
  std::promise<int> started;
  auto fut = started.get_future();
  serviceThread_ = std::thread([this, &started] { serviceMain(&started); });
  const int port = fut.get();
  if (port <= 0) {
    serviceThread_.join();
    throw std::runtime_error("cannot listen on " + config_.listenAddress + ":" +
                             std::to_string(config_.port));
  }
  port_ = port;
  if (observer_.listen) observer_.listen([this](const SyncReport& r) { onJournalSynced(r); });
  renderThread_ = std::thread([this] { renderMain(); });
  previewThread_ = std::thread([this] { previewMain(); });
  started_ = true;
}

void RenderServer::stop() {
  if (!started_) return;
  {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    shared_.stopRender = true;
  }
  shared_.renderWake.notify_all();
  shared_.previewWake.notify_all();
  renderThread_.join();
  previewThread_.join();
  stopService_ = true;
  wakeService();
  serviceThread_.join();
  if (observer_.listen) observer_.listen(nullptr);  // no report reaches a stopped server
  started_ = false;
}

void RenderServer::wakeService() {
  std::lock_guard<std::mutex> lock(contextMutex_);
  if (context_ != nullptr) lws_cancel_service(context_);
}
ServerStats RenderServer::stats() const {
  std::lock_guard<std::mutex> lock(shared_.mutex);
  ServerStats s;
  for (ViewId v : shared_.session.viewIds()) {
    s.rendersStarted[v] = shared_.scheduler.framesStarted(v);
    if (shared_.scheduler.dirty(v) || shared_.scheduler.busy(v)) s.pendingViews.push_back(v);
  }
  s.rendersFailed = shared_.rendersFailed;
  s.previewFrames = shared_.previewFrames;
  for (const auto& [id, c] : shared_.conns) {
    ConnectionStats cs = c.stats;
    cs.pendingBytes = 0;
    for (const auto& t : c.text) cs.pendingBytes += t.size();
    for (const auto& [v, f] : c.slots)
      cs.pendingBytes += f->payload.size() + protocol::kFrameHeaderBytes;
    s.connections.push_back(cs);
  }
  return s;
}

}  // namespace lensroom::server
