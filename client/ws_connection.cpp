#include "client/ws_connection.h"

#include <cstdio>
#include <cstring>

#include <libwebsockets.h>

namespace lensroom::client {
namespace {

int thunk(lws* wsi, enum lws_callback_reasons reason, void* /*user*/, void* in, size_t len) {
  lws_context* ctx = lws_get_context(wsi);
  auto* c = ctx ? static_cast<WsConnection*>(lws_context_user(ctx)) : nullptr;
  if (c == nullptr) return 0;
  return c->onCallback(wsi, static_cast<int>(reason), in, len);
}

const lws_protocols kProtocols[] = {
    {"lensroom-client", thunk, 0, 0, 0, nullptr, 0},
    {nullptr, nullptr, 0, 0, 0, nullptr, 0},
};

}  // namespace

std::unique_ptr<WsConnection> WsConnection::connect(const WsOptions& options,
                                                    std::chrono::milliseconds timeout,
                                                    std::string* error) {
  std::unique_ptr<WsConnection> c(new WsConnection());
  c->options_ = options;
  lws_set_log_level(LLL_ERR, nullptr);
  lws_context_creation_info info{};
  info.port = CONTEXT_PORT_NO_LISTEN;
  info.protocols = kProtocols;
  info.user = c.get();
  info.options = c->options_.tls ? LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT : 0;
  if (c->options_.tls && !c->options_.caFile.empty()) {
    // lws would only log an unreadable CA file and then fail every handshake: say it here.
    if (FILE* f = std::fopen(c->options_.caFile.c_str(), "rb")) {
      std::fclose(f);
    } else {
      if (error) *error = "TLS: cannot read the CA file " + c->options_.caFile;
      return nullptr;
    }
    info.client_ssl_ca_filepath = c->options_.caFile.c_str();
    info.options |= LWS_SERVER_OPTION_DISABLE_OS_CA_CERTS;  // that file only, as --ca says
  }
  c->context_ = lws_create_context(&info);
  if (c->context_ == nullptr) {
    if (error) *error = "lws_create_context failed";
    return nullptr;
  }
  lws_client_connect_info ci{};
  ci.context = c->context_;
  ci.address = c->options_.host.c_str();
  ci.port = c->options_.port;
  ci.path = c->options_.path.c_str();
  // The Host header writes an IPv6 address in brackets (RFC 7230); `address` takes it bare.
  c->hostHeader_ = c->options_.host.find(':') != std::string::npos ? "[" + c->options_.host + "]"
                                                                   : c->options_.host;
  ci.host = c->hostHeader_.c_str();
  ci.origin = c->hostHeader_.c_str();
  ci.protocol = c->options_.subprotocol.empty() ? nullptr : c->options_.subprotocol.c_str();
  ci.ssl_connection = c->options_.tls ? LCCSCF_USE_SSL : 0;
  ci.alpn = c->options_.tls ? "http/1.1" : nullptr;  // WebSocket over HTTP/1.1, never h2
  ci.pwsi = &c->wsi_;
  if (lws_client_connect_via_info(&ci) == nullptr) {
    lws_context_destroy(c->context_);
    c->context_ = nullptr;
    if (error)
      *error = "cannot start connecting to " + options.host + ":" + std::to_string(options.port);
    return nullptr;
  }
  c->thread_ = std::thread([p = c.get()] { p->serviceMain(); });
  std::unique_lock<std::mutex> lock(c->mutex_);
  const bool done = c->cv_.wait_for(lock, timeout, [&] { return c->established_ || c->closed_; });
  if (!done || !c->established_) {
    if (error)
      *error = !done ? "handshake timed out"
                     : (c->connectError_.empty() ? "connection refused" : c->connectError_);
    lock.unlock();
    c->close();
    return nullptr;
  }
  return c;
}

WsConnection::~WsConnection() {
  close();
}

void WsConnection::serviceMain() {
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_) break;
    }
    lws_service(context_, 0);
  }
  lws_context_destroy(context_);
}

void WsConnection::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!thread_.joinable()) return;
    stop_ = true;
    lws_cancel_service(context_);  // under the lock: the service thread cannot have exited yet
  }
  thread_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  closed_ = true;
  if (closeCode_ == 0) closeCode_ = 1000;
  cv_.notify_all();
}

bool WsConnection::sendText(const std::string& text) {
  // Under the lock: stop_ is still false, so the service thread has not destroyed the context.
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_ || stop_) return false;
  outbox_.push_back({false, std::vector<std::uint8_t>(text.begin(), text.end())});
  lws_cancel_service(context_);
  return true;
}

bool WsConnection::sendBinary(const std::vector<std::uint8_t>& data) {
  // Under the lock: stop_ is still false, so the service thread has not destroyed the context.
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_ || stop_) return false;
  outbox_.push_back({true, data});
  lws_cancel_service(context_);
  return true;
}

std::optional<WsMessage> WsConnection::receive(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_for(lock, timeout, [&] { return !inbox_.empty() || closed_; });
  if (inbox_.empty()) return std::nullopt;
  WsMessage m = std::move(inbox_.front());
  inbox_.pop_front();
  return m;
}

bool WsConnection::open() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return established_ && !closed_;
}

int WsConnection::closeCode() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return closeCode_;
}

std::uint64_t WsConnection::droppedMessages() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return dropped_;
}

int WsConnection::onCallback(lws* wsi, int reasonInt, void* in, std::size_t len) {
  const auto reason = static_cast<lws_callback_reasons>(reasonInt);
  switch (reason) {
    case LWS_CALLBACK_CLIENT_ESTABLISHED: {
      std::lock_guard<std::mutex> lock(mutex_);
      established_ = true;
      cv_.notify_all();
      return 0;
    }
    case LWS_CALLBACK_OPENSSL_PERFORM_SERVER_CERT_VERIFICATION:
      // len is OpenSSL's preverify_ok: 0 when the server's certificate is not trusted. lws's own
      // verdict stands (return 0); this only remembers why the handshake is about to fail.
      if (len == 0) certRejected_ = true;
      return 0;
    case LWS_CALLBACK_CLIENT_CONNECTION_ERROR: {
      std::lock_guard<std::mutex> lock(mutex_);
      connectError_ = in ? std::string(static_cast<const char*>(in), len) : "connection error";
      if (certRejected_) {
        connectError_ =
            "TLS: the server's certificate is not trusted for " + options_.host +
            (options_.caFile.empty() ? std::string(" by the system's CA store")
                                     : " by the CA file " + options_.caFile) +
            " (give its CA, or the server's own certificate, with --ca FILE): " + connectError_;
      }
      closed_ = true;
      closeCode_ = 1006;
      wsi_ = nullptr;
      cv_.notify_all();
      return 0;
    }
    case LWS_CALLBACK_WS_PEER_INITIATED_CLOSE: {
      std::lock_guard<std::mutex> lock(mutex_);
      if (len >= 2) {
        const auto* b = static_cast<const unsigned char*>(in);
        closeCode_ = (b[0] << 8) | b[1];
      }
      return 0;
    }
    case LWS_CALLBACK_CLIENT_RECEIVE: {
      if (rx_.empty()) rxBinary_ = lws_frame_is_binary(wsi) != 0;
      if (rx_.size() + len > options_.maxMessageBytes) return -1;
      const auto* p = static_cast<const std::uint8_t*>(in);
      rx_.insert(rx_.end(), p, p + len);
      if (!lws_is_final_fragment(wsi) || lws_remaining_packet_payload(wsi) != 0) return 0;
      std::lock_guard<std::mutex> lock(mutex_);
      if (inbox_.size() >= options_.maxInbox) {
        inbox_.pop_front();
        ++dropped_;
      }
      inbox_.push_back({rxBinary_, std::move(rx_)});
      rx_.clear();
      cv_.notify_all();
      return 0;
    }
    case LWS_CALLBACK_CLIENT_WRITEABLE: {
      WsMessage m;
      bool more = false;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (outbox_.empty()) return 0;
        m = std::move(outbox_.front());
        outbox_.pop_front();
        more = !outbox_.empty();
      }
      std::vector<unsigned char> buf(LWS_PRE + m.data.size());
      if (!m.data.empty()) std::memcpy(buf.data() + LWS_PRE, m.data.data(), m.data.size());
      const int n = lws_write(wsi, buf.data() + LWS_PRE, m.data.size(),
                              m.binary ? LWS_WRITE_BINARY : LWS_WRITE_TEXT);
      if (n < static_cast<int>(m.data.size())) return -1;
      if (more) lws_callback_on_writable(wsi);
      return 0;
    }
    case LWS_CALLBACK_EVENT_WAIT_CANCELLED: {
      bool pending = false;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        pending = !outbox_.empty() && established_ && !closed_;
      }
      if (pending && wsi_ != nullptr) lws_callback_on_writable(wsi_);
      return 0;
    }
    case LWS_CALLBACK_CLIENT_CLOSED: {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
      if (closeCode_ == 0) closeCode_ = 1006;
      wsi_ = nullptr;
      cv_.notify_all();
      return 0;
    }
    default:
      return 0;
  }
}

}  // namespace lensroom::client
