#include "server/startup.h"

#include <cstring>
#include <stdexcept>

#include <libwebsockets.h>

#include "server/http.h"
#include "server/log.h"

namespace lensroom::server {

namespace {

struct PerSession {
  HttpReply http;
};

int thunk(lws* wsi, enum lws_callback_reasons reason, void* user, void* in, size_t len) {
  lws_context* ctx = lws_get_context(wsi);
  auto* self = ctx ? static_cast<StartupListener*>(lws_context_user(ctx)) : nullptr;
  if (self == nullptr) return lws_callback_http_dummy(wsi, reason, user, in, len);
  return self->onCallback(wsi, static_cast<int>(reason), user, in, len);
}

const lws_protocols kProtocols[] = {
    {"lensroom-startup", thunk, sizeof(PerSession), 0, 0, nullptr, 0},
    {nullptr, nullptr, 0, 0, 0, nullptr, 0},
};

}  // namespace

StartupListener::StartupListener(const ServerConfig& config) : config_(config) {
  logLibwebsockets();
  lws_context_creation_info info{};
  info.port = config_.port;
  info.iface = config_.listenAddress.c_str();
  info.protocols = kProtocols;
  info.user = this;
  info.max_http_header_data = static_cast<unsigned short>(config_.maxHeaderBytes);
  info.timeout_secs = 5;
  info.options = LWS_SERVER_OPTION_VALIDATE_UTF8 | LWS_SERVER_OPTION_DISABLE_IPV6;
  info.alpn = "http/1.1";
  if (!config_.tlsCert.empty()) {
    info.options |= LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT | LWS_SERVER_OPTION_DISABLE_OS_CA_CERTS;
    info.ssl_cert_filepath = config_.tlsCert.c_str();
    info.ssl_private_key_filepath = config_.tlsKey.c_str();
  }
  context_ = lws_create_context(&info);
  lws_vhost* vh = context_ ? lws_get_vhost_by_name(context_, "default") : nullptr;
  port_ = vh ? lws_get_vhost_listen_port(vh) : -1;
  if (port_ <= 0) {
    if (context_) lws_context_destroy(context_);
    context_ = nullptr;
    throw std::runtime_error("cannot listen on " + config_.listenAddress + ":" +
                             std::to_string(config_.port));
  }
  thread_ = std::thread([this] {
    while (!stop_.load()) lws_service(context_, 0);
    lws_context_destroy(context_);
  });
}

StartupListener::~StartupListener() {
  close();
}

void StartupListener::close() {
  if (!thread_.joinable()) return;
  stop_ = true;
  lws_cancel_service(context_);
  thread_.join();
}

void StartupListener::setStatus(const std::string& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  status_ = status;
}

std::string StartupListener::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

int StartupListener::onCallback(lws* wsi, int reasonInt, void* user, void* in, std::size_t) {
  const auto reason = static_cast<lws_callback_reasons>(reasonInt);
  auto* ps = static_cast<PerSession*>(user);
  switch (reason) {
    case LWS_CALLBACK_HTTP_CONFIRM_UPGRADE:
      return -1;  // no WebSocket yet: the client's backoff brings it back
    case LWS_CALLBACK_HTTP: {
      if (ps == nullptr) return -1;
      const std::string_view path = in ? static_cast<const char*>(in) : "";
      const bool direct = lws_hdr_total_length(wsi, WSI_TOKEN_X_FORWARDED_FOR) <= 0;
      if (path == "/healthz" && direct)
        return beginHttpReply(wsi, HttpStatus::Ok, "ok\n", ps->http);
      if (path == "/readyz" && direct)
        return beginHttpReply(wsi, HttpStatus::Unavailable, "not ready: " + status() + "\n",
                              ps->http);
      return beginHttpReply(wsi, HttpStatus::Unavailable, "starting: " + status() + "\n", ps->http);
    }
    case LWS_CALLBACK_HTTP_WRITEABLE:
      return ps ? continueHttpReply(wsi, ps->http) : -1;
    case LWS_CALLBACK_CLOSED_HTTP:
      if (ps) endHttpReply(ps->http);
      return 0;
    default:
      return lws_callback_http_dummy(wsi, reason, user, in, 0);
  }
}

}  // namespace lensroom::server
