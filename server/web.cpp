#include "server/web.h"

#include <algorithm>
#include <cctype>
#include <optional>

namespace lensroom::server {

namespace {

bool endsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

std::string lower(std::string_view s) {
  std::string r(s);
  std::transform(r.begin(), r.end(), r.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return r;
}

// "host[:port]" with the scheme's default port made explicit, lower case.
std::string authorityWithPort(std::string_view authority, std::string_view defaultPort) {
  std::string a = lower(authority);
  // An IPv6 literal is bracketed: its port follows the closing bracket.
  const std::size_t close = a.rfind(']');
  const std::size_t colon = a.rfind(':');
  const bool hasPort = colon != std::string::npos && (close == std::string::npos || colon > close);
  if (!hasPort) {
    a.push_back(':');
    a.append(defaultPort);
  }
  return a;
}

}  // namespace

std::span<const EmbeddedFile> webFiles() {
  return {detail::kWebFiles, detail::kWebFileCount};
}

std::string_view contentTypeOf(std::string_view path) {
  if (endsWith(path, ".html")) return "text/html; charset=utf-8";
  if (endsWith(path, ".js")) return "text/javascript; charset=utf-8";
  if (endsWith(path, ".css")) return "text/css; charset=utf-8";
  if (endsWith(path, ".svg")) return "image/svg+xml";
  if (endsWith(path, ".json")) return "application/json";
  return "application/octet-stream";
}

std::optional<WebFile> findWebFile(std::string_view urlPath) {
  if (urlPath == "/") urlPath = "/index.html";
  for (const EmbeddedFile& f : webFiles()) {
    if (urlPath == f.path) return WebFile{f.path, f.body, contentTypeOf(f.path)};
  }
  return std::nullopt;
}

bool originAllowed(std::string_view origin, std::string_view host) {
  if (origin.empty()) return true;
  if (origin == "null") return false;  // an opaque origin: a sandboxed frame, a file:// page
  const std::size_t sep = origin.find("://");
  if (sep == std::string_view::npos) return true;  // not a browser's origin
  const std::string scheme = lower(origin.substr(0, sep));
  std::string_view authority = origin.substr(sep + 3);
  if (authority.empty() || authority.find('/') != std::string_view::npos || host.empty())
    return false;
  // The Host header carries no scheme: the scheme's default port stands for an absent one on
  // both sides (a page on https://h:443 and the Host "h" are the same server).
  const std::string_view defaultPort = scheme == "https" || scheme == "wss" ? "443" : "80";
  return authorityWithPort(authority, defaultPort) == authorityWithPort(host, defaultPort);
}

}  // namespace lensroom::server
