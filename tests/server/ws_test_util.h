#pragma once
// Helpers for the server's end-to-end tests: a real server on loopback, clients that play users
// through client/ws_connection.h, and a raw TCP socket for what no polite client sends.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/ws_connection.h"
#include "protocol/frame_header.h"
#include "renderer/core/reference_renderer.h"
#include "server/default_scene.h"
#include "server/server.h"
#include "tests/support/test_support.h"

namespace lensroom::test {

using namespace std::chrono_literals;
// Generous waits (sanitizer builds on a shared 2-core machine); never asserted as durations.
constexpr auto kWait = 20s;

inline server::ServerConfig testConfig() {
  server::ServerConfig c;
  c.port = 0;
  c.users = {{"rad", "Radiologist", "radiologist", "token-radiologist-0001"},
             {"sur", "Surgeon", "surgeon", "token-surgeon-00000001"},
             {"obs", "Observer", "observer", "token-observer-0000001"}};
  c.jpegQuality = 95;
  c.jpegSubsample = false;
  c.refineDelayMs = 50;
  c.renderThreads = 1;
  c.authTimeoutS = 1;
  return c;
}

inline std::unique_ptr<server::RenderServer> startServer(server::ServerConfig c = testConfig(),
                                                         server::RendererFactory f = {}) {
  if (!f) f = [] { return std::make_unique<ReferenceRenderer>(); };
  auto s = std::make_unique<server::RenderServer>(c, server::builtinScene(16, 32), f);
  s->start();
  return s;
}

struct Frame {
  protocol::FrameHeader header;
  std::vector<std::uint8_t> jpeg;
};

// One user's connection: sends JSON, and sorts what arrives into text messages and frames.
class TestClient {
 public:
  explicit TestClient(int port)
      : TestClient([port] {
          client::WsOptions o;
          o.port = port;
          return o;
        }()) {}
  explicit TestClient(const client::WsOptions& o) {
    std::string err;
    conn_ = client::WsConnection::connect(o, kWait, &err);
    EXPECT_TRUE(conn_) << err;
  }
  bool ok() const { return conn_ != nullptr; }
  void send(const nlohmann::json& j) { conn_->sendText(j.dump()); }
  void sendRaw(const std::string& s) { conn_->sendText(s); }

  // Reads until a text message satisfies `pred` (every message seen is kept in `texts`).
  std::optional<nlohmann::json> waitText(const std::function<bool(const nlohmann::json&)>& pred,
                                         std::chrono::milliseconds timeout = kWait) {
    for (std::size_t i = seenText_; i < texts.size(); ++i) {
      if (pred(texts[i])) {
        seenText_ = i + 1;
        return texts[i];
      }
    }
    seenText_ = texts.size();
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (!pump(100ms)) continue;
      if (texts.size() > seenText_) {
        seenText_ = texts.size();
        if (pred(texts.back())) return texts.back();
      }
    }
    return std::nullopt;
  }
  std::optional<nlohmann::json> waitType(const std::string& type,
                                         std::chrono::milliseconds timeout = kWait) {
    return waitText([&](const nlohmann::json& j) { return j.value("type", "") == type; }, timeout);
  }
  std::optional<Frame> waitFrame(const std::function<bool(const Frame&)>& pred,
                                 std::chrono::milliseconds timeout = kWait) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      for (std::size_t i = seenFrame_; i < frames.size(); ++i) {
        if (pred(frames[i])) {
          seenFrame_ = i + 1;
          return frames[i];
        }
      }
      seenFrame_ = frames.size();
      pump(100ms);
    }
    return std::nullopt;
  }
  // Receives one message; false on timeout.
  bool pump(std::chrono::milliseconds timeout) {
    auto m = conn_->receive(timeout);
    if (!m) return false;
    if (!m->binary) {
      texts.push_back(nlohmann::json::parse(m->text()));
      return true;
    }
    std::size_t off = 0;
    std::string why;
    auto h = protocol::decodeFrameHeader(m->data.data(), m->data.size(), &off, &why);
    EXPECT_TRUE(h) << why;
    if (h)
      frames.push_back(
          {*h, std::vector<std::uint8_t>(m->data.begin() + static_cast<long>(off), m->data.end())});
    return true;
  }
  nlohmann::json hello(const std::string& token) {
    send({{"type", "hello"}, {"protocol", 1}, {"token", token}, {"name", "test"}});
    auto w = waitType("welcome");
    EXPECT_TRUE(w) << "no welcome";
    return w.value_or(nlohmann::json());
  }
  client::WsConnection& conn() { return *conn_; }

  std::vector<nlohmann::json> texts;
  std::vector<Frame> frames;

 private:
  std::unique_ptr<client::WsConnection> conn_;
  std::size_t seenText_ = 0, seenFrame_ = 0;
};

// ---- raw TCP ------------------------------------------------------------------------------

inline int rawConnect(int port, int rcvbuf = 0) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (rcvbuf > 0) ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

inline void rawWrite(int fd, const std::string& s) {
  std::size_t done = 0;
  while (done < s.size()) {
    const ssize_t n = ::send(fd, s.data() + done, s.size() - done, MSG_NOSIGNAL);
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

// Reads what arrives until the peer closes or `timeout` passes with nothing new.
inline std::string rawReadAll(int fd, std::chrono::milliseconds timeout) {
  std::string out;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

inline std::string upgradeRequest(const std::string& extraHeaders) {
  return "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: Upgrade\r\n" + extraHeaders + "\r\n";
}

inline std::string wsHandshake() {
  return upgradeRequest(
      "Upgrade: websocket\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
      "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: lensroom.v1\r\n");
}

// A masked client text frame (RFC 6455 5.2), any length.
inline std::string wsTextFrame(const std::string& payload) {
  std::string f;
  f.push_back(static_cast<char>(0x81));
  const std::size_t n = payload.size();
  if (n < 126) {
    f.push_back(static_cast<char>(0x80 | n));
  } else if (n < 65536) {
    f.push_back(static_cast<char>(0x80 | 126));
    f.push_back(static_cast<char>(n >> 8));
    f.push_back(static_cast<char>(n & 0xff));
  } else {
    f.push_back(static_cast<char>(0x80 | 127));
    for (int i = 7; i >= 0; --i) f.push_back(static_cast<char>((n >> (8 * i)) & 0xff));
  }
  const char mask[4] = {0x11, 0x22, 0x33, 0x44};
  f.append(mask, 4);
  for (std::size_t i = 0; i < n; ++i) f.push_back(static_cast<char>(payload[i] ^ mask[i % 4]));
  return f;
}

// Opens a WebSocket on a raw socket and reads the 101 response; -1 on failure.
inline int rawWebSocket(int port, int rcvbuf = 0) {
  const int fd = rawConnect(port, rcvbuf);
  if (fd < 0) return -1;
  rawWrite(fd, wsHandshake());
  std::string resp;
  char c;
  while (resp.find("\r\n\r\n") == std::string::npos && ::recv(fd, &c, 1, 0) == 1) resp.push_back(c);
  if (resp.find(" 101 ") == std::string::npos) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// ---- plain HTTP --------------------------------------------------------------------------

// An HTTP reply as read off a raw socket: the status line, the headers (lower case when
// `lowerHeaders`), the body.
struct HttpReply {
  std::string status, headers, body;
};

inline HttpReply httpRequest(int port, const std::string& request, bool lowerHeaders = false) {
  const int fd = rawConnect(port);
  EXPECT_GE(fd, 0);
  rawWrite(fd, request);
  const std::string r = rawReadAll(fd, std::chrono::milliseconds(3000));
  ::close(fd);
  HttpReply out;
  const auto eol = r.find("\r\n"), end = r.find("\r\n\r\n");
  if (eol == std::string::npos || end == std::string::npos) return out;
  out.status = r.substr(0, eol);
  out.headers = r.substr(eol + 2, end - eol - 2);
  if (lowerHeaders) {
    for (char& c : out.headers) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  out.body = r.substr(end + 4);
  return out;
}

// GET `path` on loopback, one request per connection.
inline HttpReply httpGet(int port, const std::string& path, bool lowerHeaders = false) {
  return httpRequest(port,
                     "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
                     lowerHeaders);
}

}  // namespace lensroom::test
