#pragma once
// The render server: one session served over WebSockets (libwebsockets 4.1), frames rendered on a
// render thread and streamed as JPEG. server.cpp holds its start and stop, service.cpp the service
// thread, render_loop.cpp the render and preview threads, renderer_factory.cpp the renderer it
// makes and the frames its views can reach.
//
// Threads and what they touch (the contract every member comment below refers to):
//  * service thread (serviceMain): the ONLY thread that calls libwebsockets, except
//    lws_cancel_service(). Owns every `lws*`, the per-connection receive buffers and rate
//    limiters (ServiceConn). Parses and validates input outside any lock; applies accepted input
//    under Shared::mutex.
//  * render thread (renderMain): owns the Renderer (and its EGL context, for gl) and the JPEG
//    encoder. Takes a snapshot under Shared::mutex, renders and encodes WITHOUT the lock, then
//    publishes the frame into each subscriber's slot under the lock and wakes the service thread
//    with lws_cancel_service().
//  * preview thread (previewMain): while the renderer builds a frame's GL variant in the
//    background, draws that frame with the CPU reference and its own JPEG encoder, and publishes it
//    as the render thread does; the render thread goes on with the other views meanwhile.
//  * any thread: start(), stop(), stats(), inspect() (they take Shared::mutex).
// Hand-over is through bounded slots: one frame per (connection, view), newest wins; text output
// per connection is a bounded queue plus one coalesced "state" flag.
//
// Every accepted input passes through acceptInput(), the one place a journal hooks in
// through InputObserver, with the session time the input was applied at.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "protocol/frame_header.h"
#include "protocol/messages.h"
#include "renderer/core/renderer.h"
#include "renderer/core/scene_file.h"
#include "server/config.h"
#include "server/metrics.h"
#include "server/scheduler.h"
#include "server/session.h"
#include "server/store.h"

struct lws;
struct lws_context;

namespace lensroom::server {

class JpegEncoder;

// Creates the renderer; called once, ON THE RENDER THREAD (a GL renderer makes its context there).
using RendererFactory = std::function<std::unique_ptr<Renderer>()>;
// The renderer named by the config ("gl" or "cpu"); gl falls back to cpu, saying so on `log`,
// when no EGL context can be made.
RendererFactory rendererFactoryFor(const ServerConfig& c);
// The settings of the server's full-quality or interactive frames.
RenderSettings renderSettingsFor(const ServerConfig& c, bool fullQuality);
// The frames of every view that one step of `userId`'s would change, as that step leaves them:
// each preset, each mode of their focus and of their context, trace on and off, a sculpt save and
// a clear (one key each in the client), applied to their own lens where their role may.
std::vector<FrameSnapshot> nextFrames(const Session& session, const std::string& userId, TimeUs t);
// Every frame the session's views can show at `t` as it stands, and nextFrames() of every user
// with a view.
std::vector<FrameSnapshot> reachableFrames(const Session& session, TimeUs t);
// lensroom-serve --warm-shader-cache: builds the GL variants of reachableFrames() at both
// qualities into the config's shader_cache_dir (a container image's build step), then returns.
int warmShaderCache(const ServerConfig& c, Scene scene, std::ostream& log);

// An input that passed validation and authority and has just been applied.
struct AcceptedInput {
  TimeUs timeUs = 0;  // the session time it was applied at
  std::string userId;
  std::uint64_t connection = 0;
  const protocol::ClientMessage* message = nullptr;  // valid during the call only
  const Session* session = nullptr;  // the session after the input (valid during the call only)
};
// What the observer made of an accepted input: an error to send instead of the acknowledgement
// (the input was applied but could not be made durable), or the record that must be durable
// before the acknowledgement may go (none: it may go at once).
struct InputDisposition {
  std::optional<protocol::ProtocolError> error;
  std::optional<std::uint64_t> waitForRecord;
};
// From the observer's sync thread, with no server lock held: every record up to `upTo` is
// durable; with `error` set, a sync failed and no later record will be.
struct SyncReport {
  std::uint64_t upTo = 0;
  std::optional<std::string> error;
};
using SyncListener = std::function<void(const SyncReport&)>;
// What a journal has written so far (the server's /metrics).
struct JournalCounters {
  std::uint64_t records = 0;
  std::uint64_t bytes = 0;
};
struct InputObserver {
  // Called on the service thread with Shared::mutex held, after the input changed the session and
  // before its acknowledgement is queued. It must not wait for the disk: a journal only appends
  // here and syncs on its own thread (group commit), then reports through the listener.
  std::function<InputDisposition(const AcceptedInput&)> accept;
  // The server registers its listener here at start and clears it (nullptr) at stop; clearing
  // returns once no report is running.
  std::function<void(SyncListener)> listen;
  // Optional, any thread: the journal's counters.
  std::function<JournalCounters()> counters;
  explicit operator bool() const { return static_cast<bool>(accept); }
};

// The scene's volumes must fit in memory_budget_mb: throws ConfigError "/memory_budget_mb: ..."
// naming both sizes otherwise. RenderServer::start() checks it before it listens.
void checkMemoryBudget(const ServerConfig& c, const Scene& scene);

// A scene-file loader whose datasets share memory_budget_mb: each is refused from its header,
// before its data is read, when what it needs to load and what the earlier ones hold exceed it.
DatasetLoader budgetedDatasetLoader(const ServerConfig& c);

// Declares every metric the server keeps (docs/operations.md lists them).
void declareServerMetrics(Metrics& m);

// The session a config describes: its users (with their tokens) in `scene`.
Session sessionForConfig(const ServerConfig& c, Scene scene);

struct ConnectionStats {
  std::uint64_t id = 0;
  std::string userId;            // "" before hello
  std::size_t pendingBytes = 0;  // queued for this connection and not yet handed to lws
  std::uint64_t framesSent = 0;
  std::uint64_t framesReplaced = 0;  // a newer frame took the slot before the old one was sent
  std::uint64_t textDropped = 0;
  std::uint64_t inputsDropped = 0;  // over the rate limit
  std::uint64_t inputsParsed = 0;   // messages parsed (over the rate, most are not)
};
struct ServerStats {
  std::map<ViewId, std::uint64_t> rendersStarted;
  std::vector<ViewId> pendingViews;  // dirty, awaiting refinement, or rendering now
  std::uint64_t rendersFailed = 0;
  // Frames drawn by the CPU reference while their view's GL shader variant was building.
  std::uint64_t previewFrames = 0;
  std::vector<ConnectionStats> connections;
};

class RenderServer {
 public:
  RenderServer(ServerConfig config, Scene scene, RendererFactory factory,
               InputObserver observer = {});
  // Serves an existing session (recovered from a journal) whose clock resumes at `startUs`.
  RenderServer(ServerConfig config, Session session, TimeUs startUs, RendererFactory factory,
               InputObserver observer = {});
  ~RenderServer();
  RenderServer(const RenderServer&) = delete;
  RenderServer& operator=(const RenderServer&) = delete;

  // Listens and starts both threads; throws std::runtime_error when it cannot listen.
  void start();
  void stop();
  int port() const { return port_.load(); }

  ServerStats stats() const;
  TimeUs sessionNow() const;
  RenderSettings renderSettings(bool fullQuality) const;
  const ServerConfig& config() const { return config_; }
  // GET /readyz: the renderer is up (the volumes are loaded before the server starts) and the
  // journal, if any, is writable; otherwise false and *why says what is not.
  bool ready(std::string* why = nullptr) const;
  // GET /metrics: the registry (server/metrics.h) with the gauges read now.
  std::string metricsText() const;
  const Metrics& metrics() const { return metrics_; }
  // Runs f(const Session&) under the lock (tests and tools).
  template <typename F>
  auto inspect(F&& f) const {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    return f(static_cast<const Session&>(shared_.session));
  }

  // libwebsockets entry points (public for the C callback table only).
  int onCallback(lws* wsi, int reason, void* user, void* in, std::size_t len);
  void onTick();

 private:
  struct OutFrame {
    protocol::FrameHeader header;  // lastInputSeq and queueMs are filled per receiver
    std::vector<std::uint8_t> payload;
    std::map<std::uint64_t, std::int64_t> seqs;  // each connection's last applied seq at snapshot
    std::chrono::steady_clock::time_point readyAt;
  };
  // Per connection, guarded by Shared::mutex (both threads).
  struct ConnShared {
    std::string userId;                                       // set by hello
    std::vector<ViewId> views;                                // subscribed views
    std::map<ViewId, std::shared_ptr<const OutFrame>> slots;  // at most one frame per view
    std::deque<std::string> text;                             // errors, acks, welcome (bounded)
    // Acks waiting for their record to be durable, and the acks and errors queued after them
    // (record unset): they go to `text` in order, so nothing overtakes a held ack.
    struct HeldText {
      std::optional<std::uint64_t> record;
      std::optional<std::int64_t> seq;
      std::string text;
    };
    std::deque<HeldText> held;
    bool stateDirty = false;  // a state message is due (coalesced)
    std::int64_t lastSeq = -1;
    bool closing = false;  // close after the queued text is written
    int closeCode = 1000;
    std::string closeReason;
    ViewId nextView = 0;        // round robin over slots
    bool storePending = false;  // a store_view of this connection is being rendered or sent
    ConnectionStats stats;
  };
  // Service thread only.
  struct ServiceConn {
    lws* wsi = nullptr;
    std::string rx;  // reassembly buffer (capped at maxMessageBytes)
    bool rxBinary = false;
    double tokens = 0;
    std::chrono::steady_clock::time_point lastRefill, connectedAt, lastRateError;
    bool authenticated = false;
    std::string peer;  // the peer's address (audit lines, per-address caps)
    // The newest message that came over the rate, unparsed (latest wins): a flood costs no parse.
    // When the rate allows, it is parsed and applied if it is continuous, else dropped.
    std::optional<std::string> overRate;
  };
  struct PreviewJob {
    RenderJob job;
    FrameSnapshot snapshot;
    std::shared_ptr<OutFrame> frame;  // its acknowledged sequence numbers already set
    std::uint64_t buildsBefore = 0;
  };
  // A full-quality frame drawn a band of rows at a time (render thread only), so that the views
  // that move meanwhile wait for one band, not for the whole frame.
  struct PieceFrame {
    RenderJob job;
    FrameSnapshot snapshot;
    std::shared_ptr<OutFrame> frame;  // its acknowledged sequence numbers already set
    std::uint64_t buildsBefore = 0;
    RenderResult result;  // the rows drawn so far, in an image of the whole frame
    int rowsDone = 0;
  };
  struct Shared {
    mutable std::mutex mutex;
    std::condition_variable renderWake;  // render thread waits here
    Session session;
    Scheduler scheduler;
    std::map<std::uint64_t, ConnShared> conns;
    std::map<ViewId, std::shared_ptr<const OutFrame>> lastFrame;  // for new subscribers
    std::uint64_t rendersFailed = 0;
    std::uint64_t previewFrames = 0;
    // Views last drawn as a preview: they render again when the renderer has built a variant.
    std::set<ViewId> awaitingBuild;
    std::uint64_t buildsFinished = 0;  // variants the renderer has built in the background
    // Frames the render thread could not draw yet (their GL variant is building), for the preview
    // thread; at most one per view (the scheduler keeps a view busy until its frame is finished).
    std::deque<PreviewJob> previewJobs;
    std::condition_variable previewWake;  // preview thread waits here
    // store_view requests for the render thread (server/store.h), in order.
    std::deque<StoreJob> storeJobs;
    // Users who changed the session since the render thread last prefetched their next steps.
    std::vector<std::string> prefetchFor;
    bool stopRender = false;
    // Published by the render thread: its renderer exists, and what it spent on shader variants.
    bool rendererUp = false;
    std::uint64_t shaderPrograms = 0;
    double shaderCompileSeconds = 0, shaderFirstDrawSeconds = 0;
    std::optional<std::string> journalError;  // the last failed sync (not ready while set)
    Shared(Session s, SchedulerConfig c) : session(std::move(s)), scheduler(c) {}
  };

  void serviceMain(std::promise<int>* started);
  void renderMain();
  // Draws the frames whose GL variant is building with the CPU reference, at interactive quality
  // on one core, so that neither the render thread nor any other view waits for a compile.
  void previewMain();
  // `result` encoded into `frame`'s payload and header (any thread, no lock held).
  // Draws the next band of `p`, about kPieceMs of rendering; true when the frame is complete.
  // No lock held; throws what the renderer throws.
  bool drawPiece(Renderer& renderer, PieceFrame& p);
  void encodeFrame(const RenderResult& result, const RenderJob& job, bool preview,
                   JpegEncoder& encoder, OutFrame& frame) const;
  // The job is finished: its frame (nullptr when the render failed) goes to every subscriber's
  // slot. Mutex held.
  void deliverFrame(const RenderJob& job, std::shared_ptr<OutFrame> frame, bool preview,
                    std::uint64_t buildsBefore);
  // Compile before anyone asks: the frames the renderer is to prefetch, at both qualities. The
  // first time the render thread has nothing to render, reachableFrames(); after that, each time
  // the renderer has no build left, the nextFrames() of a user who changed the session. Mutex
  // held. The render thread hands them to the renderer a few at a time between frames (with
  // background builds that only plans them and queues their builds behind any that a frame waits
  // for).
  std::vector<FrameSnapshot> framesToPrefetch(const Renderer& renderer, bool first);
  // Service thread: one complete message from a connection.
  void handleMessage(std::uint64_t id, ServiceConn& sc);
  void handleParsed(std::uint64_t id, ServiceConn& sc, protocol::ClientMessage msg);
  void acceptInput(std::uint64_t id, ConnShared& cs,
                   const protocol::ClientMessage& msg);     // mutex held
  void queueText(ConnShared& cs, const nlohmann::json& j);  // mutex held
  void queueError(std::uint64_t id, const protocol::ProtocolError& e,
                  std::optional<std::int64_t> seq, bool close, int closeCode = 1008);
  int writeOne(std::uint64_t id, lws* wsi);
  bool hasOutput(const ConnShared& cs) const;  // mutex held
  bool refill(ServiceConn& sc);
  void markAllStateDirty();  // mutex held
  void expireControls();     // service thread: controls past their grace
  // Service thread: an over-rate message held in sc.overRate, once a token is available.
  void takeOverRate(std::uint64_t id, ServiceConn& sc);
  void countParse(std::uint64_t id);
  void wakeService();
  // store_view (server/store.h): a request checked and queued for the render thread (mutex held);
  // the render thread's turn for the first queued one (mutex held, released while it renders);
  // the answer to the client (mutex held).
  void requestStore(std::uint64_t id, ConnShared& cs, ViewId view, std::optional<std::int64_t> seq);
  void renderStore(Renderer& renderer, std::unique_lock<std::mutex>& lock);
  void finishStore(const StoreJob& job, const StoreOutcome& out);
  // The observer's report (any thread, no lock held): releases the held acks it covers.
  void onJournalSynced(const SyncReport& r);

  const ServerConfig config_;
  mutable Metrics metrics_;  // thread-safe on its own
  RendererFactory factory_;
  InputObserver observer_;
  const std::chrono::steady_clock::time_point epoch_;  // the steady clock at session time startUs_
  const TimeUs startUs_ = 0;
  mutable Shared shared_;

  std::atomic<int> port_{0};
  std::atomic<bool> stopService_{false};
  // The lws context: created and destroyed by the service thread. Other threads use it only for
  // lws_cancel_service(), under contextMutex_, so it cannot be destroyed under them.
  std::mutex contextMutex_;
  lws_context* context_ = nullptr;  // guarded by contextMutex_
  std::thread serviceThread_, renderThread_, previewThread_;
  std::unique_ptr<StoreWorker> storeWorker_;  // from start() to stop()
  // Render thread: what each row of each view's last full-quality frame cost, ms (drawPiece).
  std::map<ViewId, std::vector<double>> pieceRowMs_;
  bool started_ = false;

  // Service thread only.
  std::map<std::uint64_t, ServiceConn> serviceConns_;
  std::uint64_t nextConnId_ = 1;
  void* tickSul_ = nullptr;  // lws_sorted_usec_list_t, allocated by the service thread
};

}  // namespace lensroom::server
