// The HTTP side of the server's port: the browser viewer's embedded files with their security
// headers, nothing else, and the WebSocket Origin rule that protects the viewer's users. A real
// server on loopback, spoken to over raw TCP.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "server/web.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

using server::originAllowed;

// A request's reply, headers in lower case.
HttpReply send(int port, const std::string& request) {
  return httpRequest(port, request, true);
}

std::string get(const std::string& path) {
  return "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
}

std::string sourceFile(const std::string& rel) {
  std::ifstream f(sourceDir() / rel, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(WebOrigin, OnlyThePagesOwnOriginOrNoBrowserAtAll) {
  EXPECT_TRUE(originAllowed("http://127.0.0.1:8610", "127.0.0.1:8610"));
  EXPECT_TRUE(originAllowed("HTTP://Theatre.Example:8610", "theatre.example:8610"));
  // The default port stands for an absent one on both sides (a TLS proxy in front).
  EXPECT_TRUE(originAllowed("https://theatre.example", "theatre.example"));
  EXPECT_TRUE(originAllowed("https://theatre.example", "theatre.example:443"));
  EXPECT_TRUE(originAllowed("http://[::1]:8610", "[::1]:8610"));
  EXPECT_FALSE(originAllowed("https://theatre.example", "theatre.example:8443"));
  EXPECT_FALSE(originAllowed("http://theatre.example", "theatre.example:443"));
  EXPECT_FALSE(originAllowed("http://elsewhere.example:8610", "127.0.0.1:8610"));
  EXPECT_FALSE(originAllowed("http://127.0.0.1:8611", "127.0.0.1:8610"));
  EXPECT_FALSE(originAllowed("http://[::1]:8611", "[::1]:8610"));
  EXPECT_FALSE(originAllowed("null", "127.0.0.1:8610"));  // a sandboxed frame or file:// page
  EXPECT_FALSE(originAllowed("http://127.0.0.1:8610/path", "127.0.0.1:8610"));
  EXPECT_FALSE(originAllowed("http://", "127.0.0.1:8610"));
  EXPECT_FALSE(originAllowed("http://127.0.0.1:8610", ""));
  // Not from a page: no Origin, or the native client's bare host name.
  EXPECT_TRUE(originAllowed("", "127.0.0.1:8610"));
  EXPECT_TRUE(originAllowed("127.0.0.1", "127.0.0.1:8610"));
}

TEST(WebFiles, EveryFileUnderWebIsEmbeddedWithItsType) {
  std::size_t n = 0;
  for (const auto& f : server::webFiles()) {
    ++n;
    EXPECT_EQ(server::findWebFile(f.path)->body, sourceFile(std::string("web") + f.path)) << f.path;
    EXPECT_NE(server::contentTypeOf(f.path), "application/octet-stream") << f.path;
  }
  EXPECT_GE(n, 6u);
  EXPECT_EQ(server::findWebFile("/")->path, "/index.html");
  EXPECT_FALSE(server::findWebFile("/../server/main.cpp"));
  EXPECT_FALSE(server::findWebFile("index.html"));
  EXPECT_FALSE(server::findWebFile("/index.html/"));
}

TEST(WebHttp, ServesTheViewerWithItsSecurityHeadersAndNothingElse) {
  auto srv = startServer();
  const HttpReply index = send(srv->port(), get("/"));
  EXPECT_NE(index.status.find(" 200"), std::string::npos) << index.status;
  EXPECT_NE(index.headers.find("content-type: text/html; charset=utf-8"), std::string::npos);
  EXPECT_NE(index.headers.find("content-security-policy: default-src 'none'; script-src 'self';"),
            std::string::npos)
      << index.headers;
  EXPECT_NE(index.headers.find("x-content-type-options: nosniff"), std::string::npos);
  EXPECT_NE(index.headers.find("x-frame-options: deny"), std::string::npos);
  EXPECT_EQ(index.body, sourceFile("web/index.html"));
  // No inline script anywhere: the policy would refuse it.
  EXPECT_EQ(index.body.find("<script>"), std::string::npos);
  const HttpReply app = send(srv->port(), get("/app.js"));
  EXPECT_NE(app.headers.find("content-type: text/javascript"), std::string::npos);
  EXPECT_EQ(app.body, sourceFile("web/app.js"));
  // Larger than one piece of the reply: written across several writable callbacks.
  for (const auto& f : server::webFiles()) {
    const HttpReply r = send(srv->port(), get(f.path));
    EXPECT_EQ(r.body.size(), std::string_view(f.body).size()) << f.path;
  }
  for (const char* path : {"/nothing", "/../server/main.cpp", "/%2e%2e/CMakeLists.txt",
                           "/web/index.html", "/input.js/x"}) {
    const HttpReply r = send(srv->port(), get(path));
    EXPECT_NE(r.status.find(" 404"), std::string::npos) << path << ": " << r.status;
    EXPECT_EQ(r.body.find("<!doctype"), std::string::npos) << path;
  }
  // lws takes the query off and resolves dot segments before the table is asked: whatever such a
  // path names, it is one of the viewer's files or nothing.
  for (const char* path : {"/index.html?x=1/../../etc/passwd", "/x/../../../app.js", "/./"}) {
    const HttpReply r = send(srv->port(), get(path));
    bool known = r.status.find(" 404") != std::string::npos;
    for (const auto& f : server::webFiles()) known = known || r.body == f.body;
    EXPECT_TRUE(known) << path << ": " << r.status;
  }
  const HttpReply post = send(
      srv->port(),
      "POST / HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 5\r\nConnection: close\r\n\r\nhello");
  EXPECT_NE(post.status.find(" 405"), std::string::npos) << post.status;
  // The WebSocket side still works after all that.
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
}

TEST(WebHttp, TheViewerCanBeSwitchedOff) {
  auto cfg = testConfig();
  cfg.webViewer = false;
  auto srv = startServer(cfg);
  EXPECT_NE(send(srv->port(), get("/")).status.find(" 404"), std::string::npos);
  EXPECT_NE(send(srv->port(), get("/app.js")).status.find(" 404"), std::string::npos);
}

TEST(WebOrigin, ABrowserPageOfAnotherSiteCannotOpenTheSocket) {
  auto handshake = [](int port, const std::string& headers) {
    const int fd = rawConnect(port);
    rawWrite(fd, "GET / HTTP/1.1\r\n" + headers +
                     "Connection: Upgrade\r\nUpgrade: websocket\r\n"
                     "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                     "Sec-WebSocket-Protocol: lensroom.v1\r\n\r\n");
    const std::string r = rawReadAll(fd, 1000ms);
    ::close(fd);
    return r.substr(0, r.find("\r\n")).find(" 101 ") != std::string::npos;
  };
  auto srv = startServer();
  const int p = srv->port();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(p) + "\r\n";
  EXPECT_TRUE(handshake(p, host + "Origin: http://127.0.0.1:" + std::to_string(p) + "\r\n"));
  EXPECT_FALSE(handshake(p, host + "Origin: http://evil.example\r\n"));
  EXPECT_FALSE(handshake(p, host + "Origin: null\r\n"));
  EXPECT_TRUE(handshake(p, host));  // no Origin: not a page
  // The native client (which sends its host as Origin) connects as before.
  TestClient rad(p);
  rad.hello("token-radiologist-0001");
  // Without the viewer, or with an allow list, the rules are as configured.
  auto cfg = testConfig();
  cfg.webViewer = false;
  auto open = startServer(cfg);
  EXPECT_TRUE(handshake(open->port(), "Host: 127.0.0.1\r\nOrigin: http://evil.example\r\n"));
}

}  // namespace
}  // namespace lensroom::test
