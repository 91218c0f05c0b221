#include "server/http.h"

#include <algorithm>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include <libwebsockets.h>

namespace lensroom::server {

namespace {

constexpr std::size_t kPiece = 16 * 1024;  // body bytes per writable callback

bool addHeader(lws* wsi, const char* name, const std::string& value, unsigned char** p,
               unsigned char* end) {
  return lws_add_http_header_by_name(wsi, reinterpret_cast<const unsigned char*>(name),
                                     reinterpret_cast<const unsigned char*>(value.data()),
                                     static_cast<int>(value.size()), p, end) == 0;
}

// The status line and headers (every reply carries the security headers); -1 on failure.
int writeHeaders(lws* wsi, unsigned status, std::string_view contentType, std::size_t length) {
  unsigned char buf[LWS_PRE + 2048];
  unsigned char* start = buf + LWS_PRE;
  unsigned char* p = start;
  unsigned char* end = buf + sizeof(buf) - 1;
  const std::string type(contentType);
  if (lws_add_http_common_headers(wsi, status, type.c_str(), static_cast<lws_filepos_t>(length), &p,
                                  end) != 0)
    return -1;
  const bool ok =
      addHeader(wsi, "content-security-policy:", kContentSecurityPolicy, &p, end) &&
      addHeader(wsi, "x-content-type-options:", "nosniff", &p, end) &&
      addHeader(wsi, "referrer-policy:", "no-referrer", &p, end) &&
      addHeader(wsi, "x-frame-options:", "DENY", &p, end) &&
      // Small files, revalidated each time: an upgraded server's viewer is used at once.
      addHeader(wsi, "cache-control:", "no-cache", &p, end);
  if (!ok || lws_finalize_write_http_header(wsi, start, &p, end) != 0) return -1;
  return 0;
}

}  // namespace

namespace {

bool isGet(lws* wsi) {
  return lws_hdr_total_length(wsi, WSI_TOKEN_GET_URI) > 0;
}

int refuse(lws* wsi, unsigned status) {
  lws_return_http_status(wsi, status, nullptr);
  return -1;  // an error reply closes the connection
}

int start(lws* wsi, unsigned status, std::string_view contentType, HttpReply& reply) {
  reply.active = true;
  reply.sent = 0;
  if (writeHeaders(wsi, status, contentType, reply.body.size()) != 0) return -1;
  lws_callback_on_writable(wsi);
  return 0;
}

}  // namespace

void endHttpReply(HttpReply& reply) {
  delete reply.owned;
  reply = HttpReply{};
}

int beginHttpReply(lws* wsi, const char* path, bool serveViewer, HttpReply& reply) {
  endHttpReply(reply);
  // POST, PUT, OPTIONS, ...: nothing here takes a body.
  if (!isGet(wsi)) return refuse(wsi, HTTP_STATUS_METHOD_NOT_ALLOWED);
  const std::optional<WebFile> file =
      serveViewer && path != nullptr ? findWebFile(path) : std::nullopt;
  if (!file) return refuse(wsi, HTTP_STATUS_NOT_FOUND);
  reply.body = file->body;
  return start(wsi, HTTP_STATUS_OK, file->contentType, reply);
}

int beginHttpReply(lws* wsi, HttpStatus status, std::string body, HttpReply& reply,
                   std::string_view contentType) {
  endHttpReply(reply);
  if (!isGet(wsi)) return refuse(wsi, HTTP_STATUS_METHOD_NOT_ALLOWED);
  reply.owned = new std::string(std::move(body));
  reply.body = *reply.owned;
  return start(wsi, static_cast<unsigned>(status), contentType, reply);
}

int continueHttpReply(lws* wsi, HttpReply& reply) {
  if (!reply.active) return -1;
  const std::string_view body = reply.body;
  const std::size_t n = std::min(kPiece, body.size() - reply.sent);
  const bool last = reply.sent + n == body.size();
  std::vector<unsigned char> buf(LWS_PRE + n);
  std::memcpy(buf.data() + LWS_PRE, body.data() + reply.sent, n);
  if (lws_write(wsi, buf.data() + LWS_PRE, n, last ? LWS_WRITE_HTTP_FINAL : LWS_WRITE_HTTP) !=
      static_cast<int>(n))
    return -1;
  reply.sent += n;
  if (!last) {
    lws_callback_on_writable(wsi);
    return 0;
  }
  endHttpReply(reply);
  return lws_http_transaction_completed(wsi) ? -1 : 0;
}

}  // namespace lensroom::server
