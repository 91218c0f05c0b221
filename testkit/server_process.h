#pragma once
// A real lensroom-serve as a child process, for the tests and the benchmarks that talk to it over
// loopback: started with its output in a log file, ready once it prints where it listens, its CPU
// time and memory read from /proc, stopped cleanly or killed.
#include <sys/types.h>

#include <csignal>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

namespace lensroom::test {

struct ProcSample {
  double tS = 0;     // seconds since the case started (time series only)
  double cpuS = 0;   // user + system seconds so far
  double rssMb = 0;  // resident set
};

class ServerProcess {
 public:
  // Runs `serve` ARGS... with its stdout and stderr to `log` and waits up to `wait` for the line
  // that says where it listens ("... ws://ADDRESS:PORT/ ..."). When it exits first or says nothing
  // in time, port() is 0 and output() holds what it printed.
  ServerProcess(const std::filesystem::path& serve, const std::vector<std::string>& args,
                const std::filesystem::path& log,
                std::chrono::seconds wait = std::chrono::seconds(60));
  // stop() with a grace of 5 s.
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  const std::filesystem::path& log() const { return log_; }
  // The log so far.
  std::string output() const;
  ProcSample sample() const;

  // `signal` (SIGINT, SIGTERM, SIGHUP: the server's clean stop, a journal writes its snapshot);
  // SIGKILL after `grace`. The exit status (as waitpid gives it; -1 when it had to be killed).
  int stop(std::chrono::seconds grace, int signal = SIGINT);
  // SIGKILL: the server stops where it is.
  void kill9();

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::filesystem::path log_;
};

}  // namespace lensroom::test
