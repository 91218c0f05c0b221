#pragma once
// Plain HTTP on the server's port (libwebsockets, service thread only): GET of the browser
// viewer's files (server/web.h) with the security headers, 404 for anything else, 405 for other
// methods. Each reply is written in pieces as the socket takes them.
#include <cstddef>
#include <optional>

#include "server/web.h"

struct lws;

namespace lensroom::server {

// One connection's reply in progress (kept in lws's per-session data).
struct HttpReply {
  std::optional<WebFile> file;
  std::size_t sent = 0;
};

// LWS_CALLBACK_HTTP: starts the reply to the request for `path`. `serveViewer` false: the
// viewer is not served (404). Returns what the callback returns (-1: close).
int beginHttpReply(lws* wsi, const char* path, bool serveViewer, HttpReply& reply);
// LWS_CALLBACK_HTTP_WRITEABLE: writes the next piece of the body.
int continueHttpReply(lws* wsi, HttpReply& reply);

}  // namespace lensroom::server
