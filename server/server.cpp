// The render server's construction, start and stop, and what it reports (stats). The service
// thread is in service.cpp, the render and preview threads in render_loop.cpp, and the renderer
// the server makes and the frames it prefetches in renderer_factory.cpp.
#include "server/server.h"

#include "protocol/version.h"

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
  // dicomweb:// datasets with the config's credentials and timeouts.
  const DicomwebConfig dw = c.dicomweb;
  return [budget, dw](const std::filesystem::path& path, const LoadOptions& options) {
    LoadOptions o = options;
    o.dicomwebCredentials = dw.credentials;
    o.dicomwebConnectTimeout =
        std::chrono::milliseconds(static_cast<std::int64_t>(dw.connectTimeoutS * 1000));
    o.dicomwebTimeout = std::chrono::milliseconds(static_cast<std::int64_t>(dw.timeoutS * 1000));
    return LoadedDataset(budget->load(path, o));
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
  declareServerMetrics(metrics_);
}

void declareServerMetrics(Metrics& m) {
  using T = Metrics::Type;
  const auto seconds = Metrics::secondsBuckets();
  m.declare("lensroom_build_info", T::Gauge, "The server's version and protocol (value 1).");
  m.declare("lensroom_ready", T::Gauge, "1 while GET /readyz answers ready.");
  m.declare("lensroom_connections", T::Gauge, "Open WebSocket connections (authenticated or not).");
  m.declare("lensroom_users_connected", T::Gauge, "Users with a connection, by role.");
  m.declare("lensroom_frames_rendered_total", T::Counter,
            "Frames rendered, by view and quality (full, interactive, preview).");
  m.declare("lensroom_frames_sent_total", T::Counter, "Frames handed to a socket, by view.");
  m.declare("lensroom_frames_dropped_total", T::Counter,
            "Frames replaced by a newer one of their view before a slow reader took them.");
  m.declare("lensroom_frames_abandoned_total", T::Counter,
            "Full-quality frames given up part-drawn because their view moved, by view.");
  m.declare("lensroom_render_failures_total", T::Counter, "Renders that failed.");
  m.declare("lensroom_render_seconds", T::Histogram, "Render time per frame, by quality.", seconds);
  m.declare("lensroom_encode_seconds", T::Histogram, "Encode time per frame, by quality.", seconds);
  m.declare("lensroom_frame_queue_seconds", T::Histogram,
            "From a frame encoded to handed to a socket.", seconds);
  m.declare("lensroom_inputs_total", T::Counter, "Inputs applied, by message type.");
  m.declare("lensroom_inputs_dropped_total", T::Counter, "Messages dropped over the rate limit.");
  m.declare("lensroom_refusals_total", T::Counter, "Errors sent to clients, by error code.");
  m.declare("lensroom_stores_total", T::Counter,
            "store_view requests answered, by result (stored, failed, refused).");
  m.declare("lensroom_journal_records_total", T::Counter, "Journal records written.");
  m.declare("lensroom_journal_bytes_total", T::Counter, "Journal bytes written.");
  m.declare("lensroom_journal_sync_failures_total", T::Counter, "Journal syncs that failed.");
  m.declare("lensroom_resident_memory_bytes", T::Gauge, "The process's resident set size.");
  m.declare("lensroom_shader_programs", T::Gauge, "Shader variants compiled (GL renderer).");
  m.declare("lensroom_shader_compile_seconds", T::Gauge,
            "Time spent compiling and linking shader variants (GL renderer).");
  m.declare("lensroom_shader_first_draw_seconds", T::Gauge,
            "Time spent in the first draw of each new variant: the driver's code generation.");
  // The counters without labels read 0 from the start, so that their rates start at once.
  for (const char* c : {"lensroom_render_failures_total", "lensroom_inputs_dropped_total",
                        "lensroom_journal_records_total", "lensroom_journal_bytes_total",
                        "lensroom_journal_sync_failures_total"})
    m.add(c, {}, 0);
}

bool RenderServer::ready(std::string* why) const {
  std::lock_guard<std::mutex> lock(shared_.mutex);
  std::string w;
  if (stopService_.load()) {
    w = "stopping";
  } else if (!shared_.rendererUp) {
    w = "the renderer is starting";
  } else if (shared_.journalError) {
    w = "the journal is not writable: " + *shared_.journalError;
  }
  if (why) *why = w;
  return w.empty();
}

std::string RenderServer::metricsText() const {
  std::string why;
  const bool isReady = ready(&why);
  {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    metrics_.set("lensroom_connections", static_cast<double>(shared_.conns.size()));
    std::map<std::string, int> byRole{{"radiologist", 0}, {"surgeon", 0}, {"observer", 0}};
    for (const auto& [id, c] : shared_.conns) {
      if (c.userId.empty() || c.closing) continue;
      if (const SessionUser* u = shared_.session.user(c.userId)) ++byRole[u->role];
    }
    for (const auto& [role, n] : byRole)
      metrics_.set("lensroom_users_connected", {{"role", role}}, n);
    metrics_.set("lensroom_shader_programs", static_cast<double>(shared_.shaderPrograms));
    metrics_.set("lensroom_shader_compile_seconds", shared_.shaderCompileSeconds);
    metrics_.set("lensroom_shader_first_draw_seconds", shared_.shaderFirstDrawSeconds);
  }
  metrics_.set("lensroom_build_info",
               {{"protocol", std::to_string(protocol::kProtocolVersion)},
                {"version", std::string(protocol::projectVersion())}},
               1);
  metrics_.set("lensroom_ready", isReady ? 1 : 0);
  metrics_.set("lensroom_resident_memory_bytes", static_cast<double>(residentMemoryBytes()));
  if (observer_.counters) {
    const JournalCounters j = observer_.counters();
    // Counters from the journal's own totals: set through a delta, so the series only grows.
    metrics_.add("lensroom_journal_records_total", {},
                 static_cast<double>(j.records) - metrics_.value("lensroom_journal_records_total"));
    metrics_.add("lensroom_journal_bytes_total", {},
                 static_cast<double>(j.bytes) - metrics_.value("lensroom_journal_bytes_total"));
  }
  return metrics_.text();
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
  StoreSettings store;
  store.credentials = config_.dicomweb.credentials;
  store.seriesDescription = config_.dicomweb.seriesDescription;
  store.connectTimeout =
      std::chrono::milliseconds(static_cast<std::int64_t>(config_.dicomweb.connectTimeoutS * 1000));
  store.timeout =
      std::chrono::milliseconds(static_cast<std::int64_t>(config_.dicomweb.timeoutS * 1000));
  storeWorker_ = std::make_unique<StoreWorker>(
      std::move(store), [this](const StoreJob& job, const StoreOutcome& out) {
        {
          std::lock_guard<std::mutex> lock(shared_.mutex);
          finishStore(job, out);
        }
        wakeService();
      });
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
  storeWorker_.reset();  // a store in flight finishes; its answer still reaches the service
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
