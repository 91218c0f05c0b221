#pragma once
// Plain HTTP on the server's port (libwebsockets, service thread only): GET of the browser
// viewer's files (server/web.h) with the security headers, the operators' endpoints (/healthz,
// /readyz, /metrics: the server answers those itself), 404 for anything else, 405 for other
// methods. Each reply is written in pieces as the socket takes them.
#include <cstddef>
#include <string>
#include <string_view>

#include "server/web.h"

struct lws;

namespace lensroom::server {

// One connection's reply in progress, kept in lws's per-session data: lws allocates that zeroed
// and runs no constructor, so every member is trivial and valid all zero.
struct HttpReply {
  std::string* owned = nullptr;  // a generated body (metrics, health), freed by endHttpReply()
  std::string_view body;         // what is written: an embedded file, or *owned
  std::size_t sent = 0;
  bool active = false;
};

enum class HttpStatus : unsigned { Ok = 200, Unavailable = 503 };
inline constexpr const char* kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

// LWS_CALLBACK_HTTP for a viewer file: starts the reply to the request for `path`.
// `serveViewer` false: the viewer is not served (404). Returns what the callback returns (-1:
// close).
int beginHttpReply(lws* wsi, const char* path, bool serveViewer, HttpReply& reply);
// LWS_CALLBACK_HTTP with a body made by the server (GET only; 405 otherwise).
int beginHttpReply(lws* wsi, HttpStatus status, std::string body, HttpReply& reply,
                   std::string_view contentType = "text/plain; charset=utf-8");
// LWS_CALLBACK_HTTP_WRITEABLE: writes the next piece of the body.
int continueHttpReply(lws* wsi, HttpReply& reply);
// Frees what the reply holds (done, or LWS_CALLBACK_CLOSED_HTTP mid-reply).
void endHttpReply(HttpReply& reply);

}  // namespace lensroom::server
