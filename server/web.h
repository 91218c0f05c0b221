#pragma once
// The HTTP side of the server's port, without libwebsockets: the browser viewer's files (web/,
// embedded into the binary at build time by server/embed_web.cmake), their content types and
// security headers, and the WebSocket Origin rule that protects the viewer's users.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace lensroom::server {

struct EmbeddedFile {
  const char* path;  // "/index.html", "/app.js", ...
  const char* body;
};

namespace detail {  // written by server/embed_web.cmake
extern const EmbeddedFile kWebFiles[];
extern const std::size_t kWebFileCount;
}  // namespace detail

struct WebFile {
  std::string_view path, body, contentType;
};

// Every embedded viewer file.
std::span<const EmbeddedFile> webFiles();
// The file a GET of `urlPath` (no query) serves: "/" is "/index.html"; nothing for any other path.
// Paths are matched exactly against the table, so nothing outside it can be named.
std::optional<WebFile> findWebFile(std::string_view urlPath);
// "text/html; charset=utf-8" and so on, by extension; "application/octet-stream" otherwise.
std::string_view contentTypeOf(std::string_view path);

// Sent with every page and file: scripts and styles only from the server itself (no inline
// script, no eval), connections only back to it (the WebSocket included), no framing by others.
inline constexpr const char* kContentSecurityPolicy =
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

// The WebSocket Origin rule when no `allowed_origins` are configured and the server serves the
// viewer. A browser always sends its page's origin ("scheme://host[:port]", or "null"); a page of
// another site may open a WebSocket to any server, so only the server's own page is let through:
// the Origin's host and port must be those of the request's Host header (a proxy in front passes
// the browser's Host on). A request without an Origin, or with one that is not a browser's
// serialised origin (the native client sends its host name), is not from a page and is allowed.
bool originAllowed(std::string_view origin, std::string_view host);

}  // namespace lensroom::server
