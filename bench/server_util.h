#pragma once
// Shared by the benchmarks that drive a real lensroom-serve (server_load, live): percentiles, the
// server process (testkit/server_process.h) and a connection that says hello.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/messages.h"

#include "client/ws_connection.h"
#include "testkit/server_process.h"

namespace lensroom::bench {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double idx = p / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(idx));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (idx - static_cast<double>(lo));
}
inline double median(std::vector<double> v) {
  return percentile(std::move(v), 50.0);
}

inline int tcpConnect(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// ---- the server process ------------------------------------------------------------------------

using test::ProcSample;

// `serve` --config CONFIG --port 0 ARGS..., its output in server.log beside the config, once it
// listens (port()); std::runtime_error naming the log when it does not within 60 s.
inline std::unique_ptr<test::ServerProcess> startServe(const std::string& serve,
                                                       const fs::path& config,
                                                       const std::vector<std::string>& args) {
  std::vector<std::string> all = {"--config", config.string(), "--port", "0"};
  all.insert(all.end(), args.begin(), args.end());
  const fs::path log = config.parent_path() / "server.log";
  auto p = std::make_unique<test::ServerProcess>(serve, all, log);
  if (p->port() == 0)
    throw std::runtime_error("lensroom-serve did not listen; see " + log.string());
  return p;
}

// Connects to the server on loopback and says hello with `token` under `name`.
inline std::unique_ptr<client::WsConnection> connectAs(int port, const std::string& token,
                                                       const std::string& name) {
  client::WsOptions o;
  o.port = port;
  std::string err;
  auto conn = client::WsConnection::connect(o, 20s, &err);
  if (!conn) throw std::runtime_error(name + " client could not connect: " + err);
  conn->sendText(protocol::toJson(protocol::Hello{.token = token, .name = name}).dump());
  return conn;
}

}  // namespace lensroom::bench
