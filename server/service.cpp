// The service thread (server.h): libwebsockets' callbacks, hello and authentication, input
// parsing, rate limits, acknowledgements, and writing the queued text and frames.
#include <algorithm>
#include <cstring>
#include <future>
#include <iostream>

#include <libwebsockets.h>

#include "protocol/version.h"
#include "server/audit.h"
#include "server/http.h"
#include "server/log.h"
#include "server/server.h"

namespace lensroom::server {

using protocol::ErrorCode;
using protocol::ProtocolError;
using Clock = std::chrono::steady_clock;

namespace {

constexpr const char* kSubprotocol = "lensroom.v1";
// Housekeeping tick: auth timeouts and coalesced over-rate poses. 20 ms keeps a throttled pose
// stream at 50 updates/s, above any frame rate the renderer reaches on llvmpipe.
constexpr lws_usec_t kTickUs = 20'000;

struct TickSul {
  lws_sorted_usec_list_t sul;
  RenderServer* server;
};

struct PerSession {
  std::uint64_t id;
  HttpReply http;  // a plain HTTP request's reply in progress (server/http.h)
};

int callbackThunk(lws* wsi, enum lws_callback_reasons reason, void* user, void* in, size_t len) {
  lws_context* ctx = lws_get_context(wsi);
  auto* server = ctx ? static_cast<RenderServer*>(lws_context_user(ctx)) : nullptr;
  if (server == nullptr) return lws_callback_http_dummy(wsi, reason, user, in, len);
  return server->onCallback(wsi, static_cast<int>(reason), user, in, len);
}

void tickThunk(lws_sorted_usec_list_t* sul) {
  auto* t = lws_container_of(sul, TickSul, sul);
  t->server->onTick();
}

const lws_protocols kProtocols[] = {
    {kSubprotocol, callbackThunk, sizeof(PerSession), 0, 0, nullptr, 0},
    {nullptr, nullptr, 0, 0, 0, nullptr, 0},  // 4.1 has no LWS_PROTOCOL_LIST_TERM
};

// The audit line of an applied or refused input: refusals, and every change of control or locks.
void auditInput(const std::string& user, std::uint64_t conn, const protocol::Body& body,
                const ApplyResult& r) {
  const std::string c = std::to_string(conn);
  if (!r.ok()) {
    audit("refused", {{"user", user},
                      {"conn", c},
                      {"type", protocol::messageTypeName(body)},
                      {"code", protocol::errorCodeName(r.error->code)},
                      {"rule", r.error->rule}});
    return;
  }
  if (const auto* take = std::get_if<protocol::TakeControl>(&body)) {
    audit("take_control", {{"user", user}, {"conn", c}, {"target", take->target}});
  } else if (const auto* rel = std::get_if<protocol::ReleaseControl>(&body)) {
    audit("release_control", {{"user", user}, {"conn", c}, {"target", rel->target}});
  } else if (const auto* m = std::get_if<protocol::LockDof>(&body)) {
    auto bits = [](const std::array<bool, 3>& b) {
      return std::string{b[0] ? '1' : '0', b[1] ? '1' : '0', b[2] ? '1' : '0'};
    };
    audit("lock", {{"user", user},
                   {"conn", c},
                   {"target", m->target},
                   {"depth_only", m->depthOnly ? "1" : "0"},
                   {"translation", bits(m->translation)},
                   {"rotation", bits(m->rotation)}});
  }
}

std::string dumpJson(const nlohmann::json& j) {
  // Client strings are valid UTF-8 (the parser checks), but a cut error excerpt need not be.
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace

// ---- service thread -----------------------------------------------------------------------

void RenderServer::serviceMain(std::promise<int>* started) {
  logLibwebsockets();  // lws's own lines through the server's logger, at its level
  lws_retry_bo_t retry{};
  retry.secs_since_valid_ping = static_cast<uint16_t>(config_.pingIdleS);
  retry.secs_since_valid_hangup = static_cast<uint16_t>(config_.hangupIdleS);

  lws_context_creation_info info{};
  info.port = config_.port;  // 0: a free port, read back below
  info.iface = config_.listenAddress.c_str();
  info.protocols = kProtocols;
  info.user = this;
  info.retry_and_idle_policy = &retry;
  info.max_http_header_data = static_cast<unsigned short>(config_.maxHeaderBytes);
  info.max_http_header_pool = 16;
  info.timeout_secs = static_cast<unsigned int>(config_.authTimeoutS + 5);
  info.options = LWS_SERVER_OPTION_VALIDATE_UTF8 | LWS_SERVER_OPTION_DISABLE_IPV6;
  info.alpn = "http/1.1";  // never negotiate HTTP/2 over TLS
  if (!config_.tlsCert.empty()) {
    // The server makes no client connections: the OS CA store is not loaded for nothing.
    info.options |= LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT | LWS_SERVER_OPTION_DISABLE_OS_CA_CERTS;
    info.ssl_cert_filepath = config_.tlsCert.c_str();
    info.ssl_private_key_filepath = config_.tlsKey.c_str();
  }
  lws_context* ctx = lws_create_context(&info);
  if (ctx == nullptr) {
    started->set_value(-1);
    return;
  }
  lws_vhost* vh = lws_get_vhost_by_name(ctx, "default");
  const int port = vh ? lws_get_vhost_listen_port(vh) : -1;
  {
    std::lock_guard<std::mutex> lock(contextMutex_);
    context_ = ctx;
  }
  auto* tick = new TickSul{};
  tick->server = this;
  tickSul_ = tick;
  lws_sul_schedule(ctx, 0, &tick->sul, tickThunk, kTickUs);
  started->set_value(port);
  if (port > 0) {
    while (!stopService_.load()) lws_service(ctx, 0);
  }
  {
    std::lock_guard<std::mutex> lock(contextMutex_);
    context_ = nullptr;
  }
  lws_context_destroy(ctx);
  delete tick;
  tickSul_ = nullptr;
  serviceConns_.clear();
}

void RenderServer::onTick() {
  lws_context* ctx = nullptr;
  {
    std::lock_guard<std::mutex> lock(contextMutex_);
    ctx = context_;
  }
  if (ctx == nullptr) return;
  try {
    const auto now = Clock::now();
    for (auto& [id, sc] : serviceConns_) {
      if (!sc.authenticated && now - sc.connectedAt > std::chrono::seconds(config_.authTimeoutS)) {
        bool already = false;
        {
          std::lock_guard<std::mutex> lock(shared_.mutex);
          auto it = shared_.conns.find(id);
          already = it == shared_.conns.end() || it->second.closing;
        }
        if (!already) {
          queueError(id,
                     {ErrorCode::AuthTimeout, "",
                      "no hello within " + std::to_string(config_.authTimeoutS) + " s", ""},
                     std::nullopt, true);
        }
      }
      if (sc.overRate && refill(sc)) {
        sc.tokens -= 1.0;
        takeOverRate(id, sc);
      }
    }
    expireControls();
    for (auto& [id, sc] : serviceConns_) {
      bool pending = false;
      {
        std::lock_guard<std::mutex> lock(shared_.mutex);
        auto it = shared_.conns.find(id);
        pending = it != shared_.conns.end() && hasOutput(it->second);
      }
      if (pending) lws_callback_on_writable(sc.wsi);
    }
  } catch (const std::exception& e) {
    logger().error("tick: {}", e.what());
  }
  auto* tick = static_cast<TickSul*>(tickSul_);
  lws_sul_schedule(ctx, 0, &tick->sul, tickThunk, kTickUs);
}

void RenderServer::takeOverRate(std::uint64_t id, ServiceConn& sc) {
  const std::string text = std::move(*sc.overRate);
  sc.overRate.reset();
  countParse(id);
  protocol::ParseResult parsed = protocol::parseClientMessage(text, config_.limits);
  if (!parsed.message || !protocol::isContinuous(parsed.message->body)) {
    // Only a continuous input (the newest pose wins anyway) is worth applying late; anything else
    // over the rate is dropped, and one rate_limited error per second says so.
    {
      std::lock_guard<std::mutex> lock(shared_.mutex);
      auto it = shared_.conns.find(id);
      if (it != shared_.conns.end()) ++it->second.stats.inputsDropped;
      metrics_.add("lensroom_inputs_dropped_total");
    }
    const auto now = Clock::now();
    if (now - sc.lastRateError > std::chrono::seconds(1)) {
      sc.lastRateError = now;
      queueError(id,
                 {ErrorCode::RateLimited, "",
                  "more than " + std::to_string(static_cast<int>(config_.rateMessagesPerS)) +
                      " messages/s: messages were dropped",
                  ""},
                 parsed.seq, false);
    }
    return;
  }
  std::lock_guard<std::mutex> lock(shared_.mutex);
  auto it = shared_.conns.find(id);
  if (it != shared_.conns.end() && !it->second.closing)
    acceptInput(id, it->second, *parsed.message);
}

void RenderServer::countParse(std::uint64_t id) {
  std::lock_guard<std::mutex> lock(shared_.mutex);
  auto it = shared_.conns.find(id);
  if (it != shared_.conns.end()) ++it->second.stats.inputsParsed;
}

void RenderServer::expireControls() {
  std::lock_guard<std::mutex> lock(shared_.mutex);
  const TimeUs t = sessionNow();
  for (const auto& [owner, holder] : shared_.session.expiredControls(t)) {
    // The holder's release, applied for it and journalled like any input, so a replay ends the
    // control at the same session time.
    protocol::ClientMessage msg;
    msg.body = protocol::ReleaseControl{owner};
    ConnShared none;
    none.userId = holder;
    audit("control_expired",
          {{"lens", owner},
           {"holder", holder},
           {"grace_s", std::to_string(shared_.session.limits().controlGraceUs / 1'000'000)}});
    acceptInput(0, none, msg);
  }
}

bool RenderServer::refill(ServiceConn& sc) {
  const auto now = Clock::now();
  const double dt = std::chrono::duration<double>(now - sc.lastRefill).count();
  sc.lastRefill = now;
  sc.tokens = std::min(config_.rateBurst, sc.tokens + dt * config_.rateMessagesPerS);
  return sc.tokens >= 1.0;
}

int RenderServer::onCallback(lws* wsi, int reasonInt, void* user, void* in, std::size_t len) {
  const auto reason = static_cast<lws_callback_reasons>(reasonInt);
  try {
    switch (reason) {
      case LWS_CALLBACK_HTTP_CONFIRM_UPGRADE: {
        // Only a WebSocket upgrade goes on; "h2c" (and anything else) is hung up, keeping lws's
        // HTTP/2 code out of reach of plain-text clients (docs/security.md: lws 4.1.6).
        char up[32] = {0};
        const int n = lws_hdr_copy(wsi, up, sizeof(up), WSI_TOKEN_UPGRADE);
        if (n <= 0 || strcasecmp(up, "websocket") != 0) return -1;
        return 0;
      }
      // Plain HTTP (server/http.h): the operators' endpoints and the browser viewer's files,
      // nothing else. lws calls these without per-session data for a connection it gave up on
      // early (a header larger than its buffer, say).
      case LWS_CALLBACK_HTTP: {
        if (user == nullptr) return -1;
        HttpReply& reply = static_cast<PerSession*>(user)->http;
        const std::string_view path = in ? static_cast<const char*>(in) : "";
        // The operators' endpoints are for the probes and scrapers that reach the instance
        // itself: a request that came through a proxy (it carries X-Forwarded-For, which the
        // deploy kit's nginx and an ingress add) is answered as any unknown path.
        const bool operatorPath = path == "/healthz" || path == "/readyz" || path == "/metrics";
        if (operatorPath && lws_hdr_total_length(wsi, WSI_TOKEN_X_FORWARDED_FOR) > 0)
          return beginHttpReply(wsi, nullptr, false, reply);
        if (path == "/healthz") return beginHttpReply(wsi, HttpStatus::Ok, "ok\n", reply);
        if (path == "/readyz") {
          std::string why;
          return ready(&why) ? beginHttpReply(wsi, HttpStatus::Ok, "ready\n", reply)
                             : beginHttpReply(wsi, HttpStatus::Unavailable,
                                              "not ready: " + why + "\n", reply);
        }
        if (path == "/metrics")
          return beginHttpReply(wsi, HttpStatus::Ok, metricsText(), reply, kMetricsContentType);
        return beginHttpReply(wsi, static_cast<const char*>(in), config_.webViewer, reply);
      }
      case LWS_CALLBACK_HTTP_WRITEABLE:
        if (user == nullptr) return -1;
        return continueHttpReply(wsi, static_cast<PerSession*>(user)->http);
      case LWS_CALLBACK_CLOSED_HTTP:
        if (user != nullptr) endHttpReply(static_cast<PerSession*>(user)->http);
        return 0;
      case LWS_CALLBACK_FILTER_PROTOCOL_CONNECTION: {
        char origin[256] = {0};
        const int n = lws_hdr_copy(wsi, origin, sizeof(origin), WSI_TOKEN_ORIGIN);
        if (!config_.allowedOrigins.empty()) {
          if (n <= 0) return 1;
          for (const auto& o : config_.allowedOrigins) {
            if (o == origin) return 0;
          }
          return 1;
        }
        if (!config_.webViewer || n <= 0) return 0;
        // Serving the viewer: a browser page may connect only from the server's own origin.
        char host[256] = {0};
        lws_hdr_copy(wsi, host, sizeof(host), WSI_TOKEN_HOST);
        if (originAllowed(origin, host)) return 0;
        char peer[128] = {0};
        lws_get_peer_simple(wsi, peer, sizeof(peer));
        audit("refused_connection", {{"peer", peer}, {"why", "origin"}, {"origin", origin}});
        return 1;
      }
      case LWS_CALLBACK_ESTABLISHED: {
        auto* ps = static_cast<PerSession*>(user);
        ps->id = nextConnId_++;
        ServiceConn sc;
        sc.wsi = wsi;
        char peer[128] = {0};
        lws_get_peer_simple(wsi, peer, sizeof(peer));
        sc.peer = peer;
        // Connections that have not authenticated yet cost memory and a timer each: cap them, in
        // all and per peer address, before anything else is done for this one.
        std::size_t pending = 0, fromPeer = 0;
        for (const auto& [oid, o] : serviceConns_) {
          if (o.authenticated) continue;
          ++pending;
          if (o.peer == sc.peer) ++fromPeer;
        }
        if (pending >= config_.maxUnauthenticated ||
            fromPeer >= config_.maxUnauthenticatedPerAddress) {
          const bool perPeer = fromPeer >= config_.maxUnauthenticatedPerAddress;
          audit("refused_connection",
                {{"peer", sc.peer},
                 {"why", perPeer ? "max_unauthenticated_per_address" : "max_unauthenticated"}});
          const std::string why = perPeer ? "too many unauthenticated connections from this address"
                                          : "too many unauthenticated connections";
          lws_close_reason(wsi, static_cast<lws_close_status>(1013),
                           reinterpret_cast<unsigned char*>(const_cast<char*>(why.data())),
                           why.size());
          ps->id = 0;
          return -1;
        }
        audit("connect", {{"peer", sc.peer}, {"conn", std::to_string(ps->id)}});
        sc.tokens = config_.rateBurst;
        sc.lastRefill = sc.connectedAt = Clock::now();
        sc.lastRateError = sc.connectedAt - std::chrono::hours(1);
        serviceConns_[ps->id] = std::move(sc);
        std::lock_guard<std::mutex> lock(shared_.mutex);
        shared_.conns[ps->id] = ConnShared{};
        shared_.conns[ps->id].stats.id = ps->id;
        return 0;
      }
      case LWS_CALLBACK_RECEIVE: {
        auto* ps = static_cast<PerSession*>(user);
        auto it = serviceConns_.find(ps->id);
        if (it == serviceConns_.end()) return -1;
        ServiceConn& sc = it->second;
        if (sc.rx.empty()) sc.rxBinary = lws_frame_is_binary(wsi) != 0;
        if (sc.rx.size() + len > config_.maxMessageBytes) {
          const std::string why =
              "message larger than " + std::to_string(config_.maxMessageBytes) + " bytes";
          lws_close_reason(wsi, LWS_CLOSE_STATUS_MESSAGE_TOO_LARGE,
                           reinterpret_cast<unsigned char*>(const_cast<char*>(why.data())),
                           why.size());
          return -1;
        }
        sc.rx.append(static_cast<const char*>(in), len);
        if (!lws_is_final_fragment(wsi) || lws_remaining_packet_payload(wsi) != 0) return 0;
        handleMessage(ps->id, sc);
        sc.rx.clear();
        return 0;
      }
      case LWS_CALLBACK_SERVER_WRITEABLE: {
        auto* ps = static_cast<PerSession*>(user);
        return writeOne(ps->id, wsi);
      }
      case LWS_CALLBACK_CLOSED: {
        auto* ps = static_cast<PerSession*>(user);
        if (ps->id == 0) return 0;  // refused at ESTABLISHED
        std::string peer;
        if (auto sc = serviceConns_.find(ps->id); sc != serviceConns_.end()) peer = sc->second.peer;
        serviceConns_.erase(ps->id);
        std::lock_guard<std::mutex> lock(shared_.mutex);
        auto it = shared_.conns.find(ps->id);
        if (it != shared_.conns.end()) {
          const std::string userId = it->second.userId;
          audit("disconnect", {{"peer", peer}, {"conn", std::to_string(ps->id)}, {"user", userId}});
          shared_.conns.erase(it);
          // A connection replaced by a newer one of the same user leaves the user connected.
          const bool still = std::any_of(shared_.conns.begin(), shared_.conns.end(),
                                         [&](const auto& c) { return c.second.userId == userId; });
          if (!userId.empty() && !still) {
            shared_.session.setConnected(userId, false, sessionNow());
            markAllStateDirty();
          }
        }
        return 0;
      }
      case LWS_CALLBACK_EVENT_WAIT_CANCELLED: {
        // A render finished (or stop() was called): ask for WRITEABLE where output waits.
        std::vector<lws*> ready;
        {
          std::lock_guard<std::mutex> lock(shared_.mutex);
          for (auto& [id, sc] : serviceConns_) {
            auto c = shared_.conns.find(id);
            if (c != shared_.conns.end() && hasOutput(c->second)) ready.push_back(sc.wsi);
          }
        }
        for (lws* w : ready) lws_callback_on_writable(w);
        return 0;
      }
      default:
        return lws_callback_http_dummy(wsi, reason, user, in, len);
    }
  } catch (const std::exception& e) {
    // A bug or an allocation failure: this connection goes, the server and the others stay.
    logger().error("callback {}: {}", reasonInt, e.what());
    return -1;
  } catch (...) {
    logger().error("callback {}: unknown exception", reasonInt);
    return -1;
  }
}

void RenderServer::queueError(std::uint64_t id, const ProtocolError& e,
                              std::optional<std::int64_t> seq, bool close, int closeCode) {
  std::lock_guard<std::mutex> lock(shared_.mutex);
  auto it = shared_.conns.find(id);
  if (it == shared_.conns.end()) return;
  queueText(it->second, protocol::errorMessage(e, seq));
  if (close) {
    it->second.closing = true;
    it->second.closeCode = closeCode;
    it->second.closeReason = protocol::errorCodeName(e.code);
  }
}

void RenderServer::handleMessage(std::uint64_t id, ServiceConn& sc) {
  {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    auto it = shared_.conns.find(id);
    if (it == shared_.conns.end() || it->second.closing) return;  // closing: input is ignored
  }
  const bool hasToken = refill(sc);
  if (sc.rxBinary) {
    if (hasToken) sc.tokens -= 1.0;
    queueError(id, {ErrorCode::BadMessage, "", "binary messages are not accepted from clients", ""},
               std::nullopt, !sc.authenticated);
    return;
  }
  if (!hasToken) {
    // Over the rate nothing is parsed: the message waits, unparsed, in one slot (the newest
    // replaces an older one), and is applied when the rate allows only if it is continuous.
    {
      std::lock_guard<std::mutex> lock(shared_.mutex);
      auto it = shared_.conns.find(id);
      // The message in the slot (or this one, before hello) is the one dropped.
      if (sc.overRate || !sc.authenticated) {
        if (it != shared_.conns.end()) ++it->second.stats.inputsDropped;
        metrics_.add("lensroom_inputs_dropped_total");
      }
    }
    if (sc.authenticated) sc.overRate = std::move(sc.rx);
    return;
  }
  sc.tokens -= 1.0;
  // A held over-rate input is older than this one: it goes first, or the tick would apply it
  // after, and an older pose would win over the newest.
  if (sc.overRate) takeOverRate(id, sc);
  countParse(id);
  protocol::ParseResult parsed = protocol::parseClientMessage(sc.rx, config_.limits);
  if (!parsed.message) {
    // Before hello nothing else is accepted: a bad first message closes the connection.
    queueError(id, parsed.error, parsed.seq, !sc.authenticated);
    return;
  }
  handleParsed(id, sc, std::move(*parsed.message));
}

void RenderServer::handleParsed(std::uint64_t id, ServiceConn& sc, protocol::ClientMessage msg) {
  const auto* hello = std::get_if<protocol::Hello>(&msg.body);
  if (!sc.authenticated) {
    if (hello == nullptr) {
      queueError(id, {ErrorCode::NotAuthenticated, "/type", "the first message must be hello", ""},
                 msg.seq, true);
      return;
    }
    if (hello->protocol != protocol::kProtocolVersion) {
      queueError(
          id,
          {ErrorCode::BadVersion, "/protocol",
           "/protocol: this server speaks protocol " + std::to_string(protocol::kProtocolVersion),
           ""},
          msg.seq, true);
      return;
    }
    std::lock_guard<std::mutex> lock(shared_.mutex);
    auto it = shared_.conns.find(id);
    if (it == shared_.conns.end()) return;
    const SessionUser* u = shared_.session.userByToken(hello->token);
    if (u == nullptr) {
      audit("auth_failed", {{"peer", sc.peer}, {"conn", std::to_string(id)}});
      queueText(it->second,
                protocol::errorMessage({ErrorCode::BadToken, "/token", "/token: unknown token", ""},
                                       msg.seq));
      it->second.closing = true;
      it->second.closeCode = 1008;
      it->second.closeReason = "bad_token";
      return;
    }
    // One connection per user: the newest wins (a client that reconnects before its old socket
    // timed out takes over at once); the older is told why and closed.
    for (auto& [oid, other] : shared_.conns) {
      if (oid == id || other.userId != u->id || other.closing) continue;
      queueText(
          other,
          protocol::errorMessage(
              {ErrorCode::Replaced, "",
               "another connection of \"" + u->id + "\" authenticated; this one is closed", ""},
              std::nullopt));
      other.closing = true;
      other.closeCode = protocol::kCloseReplaced;
      other.closeReason = "replaced";
      audit("replaced",
            {{"user", u->id}, {"conn", std::to_string(oid)}, {"by_conn", std::to_string(id)}});
    }
    sc.authenticated = true;
    it->second.userId = u->id;
    it->second.stats.userId = u->id;
    if (msg.seq) it->second.lastSeq = *msg.seq;
    const TimeUs t = sessionNow();
    shared_.session.setConnected(u->id, true, t);
    audit("auth",
          {{"peer", sc.peer}, {"conn", std::to_string(id)}, {"user", u->id}, {"role", u->role}});
    nlohmann::json welcome = shared_.session.welcomeJson(u->id, t);
    const auto& seeing = config_.patientInfoRoles;
    if (std::find(seeing.begin(), seeing.end(), u->role) != seeing.end()) {
      if (auto study = shared_.session.studyJson(); !study.is_null()) welcome["study"] = study;
    }
    queueText(it->second, welcome);
    markAllStateDirty();
    it->second.stateDirty = false;  // the welcome carries the state
    return;
  }
  if (hello != nullptr) {
    queueError(id, {ErrorCode::AlreadyAuthenticated, "/type", "hello was already accepted", ""},
               msg.seq, false);
    return;
  }
  std::lock_guard<std::mutex> lock(shared_.mutex);
  auto it = shared_.conns.find(id);
  if (it == shared_.conns.end()) return;
  acceptInput(id, it->second, msg);
}

void RenderServer::acceptInput(std::uint64_t id, ConnShared& cs,
                               const protocol::ClientMessage& msg) {
  const TimeUs t = sessionNow();  // read under the lock: inputs and snapshots stay ordered
  ApplyResult r = shared_.session.apply(cs.userId, msg.body, t);
  auditInput(cs.userId, id, msg.body, r);
  if (!r.ok()) {
    queueText(cs, protocol::errorMessage(*r.error, msg.seq));
    return;
  }
  metrics_.add("lensroom_inputs_total", {{"type", protocol::messageTypeName(msg.body)}});
  if (r.store) {  // changes nothing: not journalled, answered when stored (server/store.h)
    requestStore(id, cs, *r.store, msg.seq);
    return;
  }
  // The journal appends here and syncs on its own thread: nothing under this lock waits for the
  // disk.
  InputDisposition disposition;
  if (observer_)
    disposition = observer_.accept(AcceptedInput{t, cs.userId, id, &msg, &shared_.session});
  if (msg.seq) cs.lastSeq = *msg.seq;
  const bool continuous = protocol::isContinuous(msg.body);
  // The user who made a discrete change waits for it in their own view: that view goes first.
  const std::optional<ViewId> own =
      cs.userId.empty() ? std::nullopt : shared_.session.viewOfUser(cs.userId);
  for (ViewId v : r.dirtyViews) shared_.scheduler.markDirty(v, t, continuous, own && v == *own);
  // A change of mode, preset, trace or sculpt: the render thread prefetches this user's next steps.
  if (!continuous && !r.dirtyViews.empty() && !cs.userId.empty() &&
      std::find(shared_.prefetchFor.begin(), shared_.prefetchFor.end(), cs.userId) ==
          shared_.prefetchFor.end()) {
    shared_.prefetchFor.push_back(cs.userId);
  }
  if (r.subscription) {
    const std::vector<ViewId> old = cs.views;
    cs.views = *r.subscription;
    for (auto s = cs.slots.begin(); s != cs.slots.end();) {
      s = std::find(cs.views.begin(), cs.views.end(), s->first) == cs.views.end()
              ? cs.slots.erase(s)
              : std::next(s);
    }
    // A new subscriber gets the view's latest frame at once when it is current; otherwise the view
    // renders (it is dirty already, or it never rendered).
    for (ViewId v : cs.views) {
      if (std::find(old.begin(), old.end(), v) != old.end()) continue;
      auto lf = shared_.lastFrame.find(v);
      if (lf != shared_.lastFrame.end() && !shared_.scheduler.dirty(v) &&
          !shared_.scheduler.busy(v)) {
        cs.slots[v] = lf->second;
      } else if (lf == shared_.lastFrame.end()) {
        shared_.scheduler.markDirty(v, t, false);
      }
    }
  }
  if (r.stateChanged) markAllStateDirty();
  if (disposition.error) {
    queueText(cs, protocol::errorMessage(*disposition.error, msg.seq));
  } else if (msg.seq && !continuous && disposition.waitForRecord) {
    // Held until onJournalSynced() says the record is on disk.
    cs.held.push_back(
        {disposition.waitForRecord, msg.seq, dumpJson(protocol::ackMessage(*msg.seq))});
  } else if (msg.seq && !continuous) {
    queueText(cs, protocol::ackMessage(*msg.seq));
  }
  shared_.renderWake.notify_one();
}

void RenderServer::requestStore(std::uint64_t id, ConnShared& cs, ViewId view,
                                std::optional<std::int64_t> seq) {
  auto refuse = [&](const std::string& field, const std::string& why) {
    metrics_.add("lensroom_stores_total", {{"result", "refused"}});
    queueText(cs, protocol::errorMessage({ErrorCode::Unavailable, field, why, ""}, seq));
  };
  if (cs.storePending) return refuse("/type", "a store_view of this connection is in progress");
  const Session& s = shared_.session;
  const std::string name = s.viewName(view);
  auto target = storeTargetFor(s.scene(), view == kBirdseyeViewId ? std::string() : name,
                               config_.dicomweb.storeUrl);
  if (const auto* why = std::get_if<std::string>(&target)) return refuse("/view", *why);
  StoreJob job;
  job.conn = id;
  job.seq = seq;
  job.view = view;
  job.viewName = name;
  job.target = std::get<StoreTarget>(std::move(target));
  cs.storePending = true;
  shared_.storeJobs.push_back(std::move(job));
  shared_.renderWake.notify_one();
}

void RenderServer::finishStore(const StoreJob& job, const StoreOutcome& out) {
  metrics_.add("lensroom_stores_total", {{"result", out.error.empty() ? "stored" : "failed"}});
  audit("store", {{"conn", std::to_string(job.conn)},
                  {"view", job.viewName},
                  {"study", job.target.study.studyInstanceUid},
                  {"result", out.error.empty() ? "stored " + out.sopInstanceUid : "failed"}});
  auto it = shared_.conns.find(job.conn);
  if (it == shared_.conns.end()) return;  // the connection has gone; the log says what happened
  it->second.storePending = false;
  if (!out.error.empty()) {
    queueText(it->second,
              protocol::errorMessage({ErrorCode::StoreFailed, "/view", out.error, ""}, job.seq));
    return;
  }
  nlohmann::json stored = {{"type", "stored"},
                           {"view", job.viewName},
                           {"dataset", job.target.dataset},
                           {"study_instance_uid", job.target.study.studyInstanceUid},
                           {"series_instance_uid", out.seriesInstanceUid},
                           {"sop_instance_uid", out.sopInstanceUid}};
  if (job.seq) stored["seq"] = *job.seq;
  queueText(it->second, stored);
}

void RenderServer::onJournalSynced(const SyncReport& r) {
  {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    shared_.journalError = r.error;
    if (r.error) metrics_.add("lensroom_journal_sync_failures_total");
    for (auto& [id, cs] : shared_.conns) {
      while (!cs.held.empty()) {
        ConnShared::HeldText& h = cs.held.front();
        if (h.record && *h.record > r.upTo) {
          if (!r.error) break;  // later entries wait behind this one
          h.text = dumpJson(protocol::errorMessage(
              {ErrorCode::Internal, "", "applied but not durable: " + *r.error, ""}, h.seq));
          metrics_.add("lensroom_refusals_total", {{"code", "internal"}});
        }
        if (cs.text.size() < config_.maxQueuedTextMessages) {
          cs.text.push_back(std::move(h.text));
        } else {
          ++cs.stats.textDropped;
        }
        cs.held.pop_front();
      }
    }
  }
  wakeService();
}

void RenderServer::queueText(ConnShared& cs, const nlohmann::json& j) {
  if (const auto type = j.find("type"); type != j.end() && *type == "error")
    metrics_.add("lensroom_refusals_total", {{"code", j.value("code", "")}});
  if (cs.text.size() + cs.held.size() >= config_.maxQueuedTextMessages) {
    ++cs.stats.textDropped;  // the client is not reading: drop rather than grow
    return;
  }
  if (!cs.held.empty()) {
    cs.held.push_back({std::nullopt, std::nullopt, dumpJson(j)});  // never before a held ack
    return;
  }
  cs.text.push_back(dumpJson(j));
}

void RenderServer::markAllStateDirty() {
  for (auto& [id, c] : shared_.conns) {
    if (!c.userId.empty()) c.stateDirty = true;
  }
}

bool RenderServer::hasOutput(const ConnShared& cs) const {
  return !cs.text.empty() || (cs.closing && cs.held.empty()) ||
         (cs.stateDirty && !cs.userId.empty()) || !cs.slots.empty();
}

int RenderServer::writeOne(std::uint64_t id, lws* wsi) {
  std::vector<unsigned char> buf;
  lws_write_protocol kind = LWS_WRITE_TEXT;
  bool more = false;
  {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    auto it = shared_.conns.find(id);
    if (it == shared_.conns.end()) return -1;
    ConnShared& cs = it->second;
    auto putText = [&](const std::string& s) {
      buf.resize(LWS_PRE + s.size());
      std::memcpy(buf.data() + LWS_PRE, s.data(), s.size());
    };
    if (!cs.text.empty()) {
      putText(cs.text.front());
      cs.text.pop_front();
    } else if (cs.closing && cs.held.empty()) {  // held acks and errors go before the close
      const std::string why = cs.closeReason;
      lws_close_reason(wsi, static_cast<lws_close_status>(cs.closeCode),
                       reinterpret_cast<unsigned char*>(const_cast<char*>(why.data())), why.size());
      return -1;
    } else if (cs.stateDirty && !cs.userId.empty()) {
      cs.stateDirty = false;
      putText(dumpJson(shared_.session.stateJson(sessionNow())));
    } else if (!cs.slots.empty()) {
      auto s = cs.slots.lower_bound(cs.nextView);
      if (s == cs.slots.end()) s = cs.slots.begin();
      const std::shared_ptr<const OutFrame> f = s->second;
      cs.nextView = s->first + 1;
      cs.slots.erase(s);
      shared_.renderWake.notify_one();  // the view may render again (see renderMain's subscribed)
      protocol::FrameHeader h = f->header;
      auto seq = f->seqs.find(id);
      h.lastInputSeq = seq != f->seqs.end() ? seq->second : cs.lastSeq;
      h.queueMs = static_cast<float>(
          std::chrono::duration<double, std::milli>(Clock::now() - f->readyAt).count());
      std::vector<std::uint8_t> hdr;
      protocol::encodeFrameHeader(h, hdr);
      buf.resize(LWS_PRE + hdr.size() + f->payload.size());
      std::memcpy(buf.data() + LWS_PRE, hdr.data(), hdr.size());
      std::memcpy(buf.data() + LWS_PRE + hdr.size(), f->payload.data(), f->payload.size());
      kind = LWS_WRITE_BINARY;
      ++cs.stats.framesSent;
      metrics_.add("lensroom_frames_sent_total", {{"view", std::to_string(h.viewId)}});
      metrics_.observe("lensroom_frame_queue_seconds", h.queueMs / 1000.0);
    } else {
      return 0;
    }
    more = hasOutput(cs);
  }
  const std::size_t n = buf.size() - LWS_PRE;
  if (lws_write(wsi, buf.data() + LWS_PRE, n, kind) < static_cast<int>(n)) return -1;
  if (more) lws_callback_on_writable(wsi);
  return 0;
}

}  // namespace lensroom::server
