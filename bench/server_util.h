#pragma once
// Shared by the benchmarks that drive a real lensroom-serve (server_load, live): percentiles, a
// free loopback port, the server process with its CPU and memory from /proc, and a connection
// that says hello.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/messages.h"

#include "client/ws_connection.h"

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

inline int freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t len = sizeof(a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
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

struct ProcSample {
  double tS = 0;     // seconds since the case started (time series only)
  double cpuS = 0;   // user + system seconds so far
  double rssMb = 0;  // resident set
};

class ServerProcess {
 public:
  // Runs `serve` --config CONFIG --port PORT ARGS... (output to server.log beside the config) and
  // waits until it listens.
  ServerProcess(const std::string& serve, const fs::path& config, int port,
                const std::vector<std::string>& args) {
    pid_ = ::fork();
    if (pid_ == 0) {
      const std::string portArg = std::to_string(port);
      const std::string log = (config.parent_path() / "server.log").string();
      std::freopen(log.c_str(), "w", stdout);
      std::freopen(log.c_str(), "a", stderr);
      std::vector<const char*> argv = {serve.c_str(), "--config", config.c_str(), "--port",
                                       portArg.c_str()};
      for (const std::string& a : args) argv.push_back(a.c_str());
      argv.push_back(nullptr);
      ::execv(serve.c_str(), const_cast<char* const*>(argv.data()));
      std::perror("exec lensroom-serve");
      std::_Exit(127);
    }
    const auto end = Clock::now() + 60s;
    while (Clock::now() < end) {
      const int fd = tcpConnect(port);
      if (fd >= 0) {
        ::close(fd);
        return;
      }
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error("lensroom-serve exited at start; see " +
                                 (config.parent_path() / "server.log").string());
      }
      std::this_thread::sleep_for(100ms);
    }
    throw std::runtime_error("lensroom-serve did not listen within 60 s");
  }
  ~ServerProcess() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGINT);
    for (int i = 0; i < 100; ++i) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) return;
      std::this_thread::sleep_for(50ms);
    }
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  ProcSample sample() const {
    ProcSample s;
    std::ifstream stat("/proc/" + std::to_string(pid_) + "/stat");
    std::string line;
    std::getline(stat, line);
    // Fields after the command name (which is in parentheses and may hold spaces).
    std::istringstream rest(line.substr(line.rfind(')') + 2));
    std::string f;
    double utime = 0, stime = 0;
    for (int i = 3; i <= 15 && rest >> f; ++i) {
      if (i == 14) utime = std::stod(f);
      if (i == 15) stime = std::stod(f);
    }
    s.cpuS = (utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
    std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
    while (std::getline(status, line)) {
      if (line.rfind("VmRSS:", 0) == 0) s.rssMb = std::stod(line.substr(6)) / 1024.0;
    }
    return s;
  }

 private:
  pid_t pid_ = -1;
};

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
