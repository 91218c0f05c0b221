#pragma once
// An Xvfb display of the test's own for the client's window tests: started once per process on
// a free display number, DISPLAY pointed at it, stopped at exit. No window manager runs there, so
// windows sit at +0+0.
#include <signal.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

namespace lensroom::test {

class Xvfb {
 public:
  // True when a display is up (DISPLAY set to it); false (and *why) when Xvfb is missing or fails.
  static bool ensure(std::string* why) {
    static Xvfb x;
    if (!x.ok_ && why) *why = x.why_;
    return x.ok_;
  }
  ~Xvfb() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      ::waitpid(pid_, nullptr, 0);
    }
  }

 private:
  Xvfb() {
    if (::access("/usr/bin/Xvfb", X_OK) != 0) {
      why_ = "Xvfb is not installed (apt-get install xvfb)";
      return;
    }
    for (int n = 90 + static_cast<int>(::getpid() % 300); n < 1000; n += 7) {
      const std::string sock = "/tmp/.X11-unix/X" + std::to_string(n),
                        lock = "/tmp/.X" + std::to_string(n) + "-lock";
      struct stat st {};
      if (::stat(sock.c_str(), &st) == 0 || ::stat(lock.c_str(), &st) == 0) continue;
      const std::string display = ":" + std::to_string(n);
      pid_ = ::fork();
      if (pid_ == 0) {
        ::execl("/usr/bin/Xvfb", "Xvfb", display.c_str(), "-screen", "0", "640x480x24", "-nolisten",
                "tcp", static_cast<char*>(nullptr));
        ::_exit(127);
      }
      // Up to 20 s for the socket (a loaded 2-core machine); never asserted as a duration.
      for (int i = 0; i < 200; ++i) {
        if (::stat(sock.c_str(), &st) == 0) {
          ::setenv("DISPLAY", display.c_str(), 1);
          ok_ = true;
          return;
        }
        int status = 0;
        if (::waitpid(pid_, &status, WNOHANG) == pid_) {
          pid_ = -1;
          break;  // that display was taken after all: try the next
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      if (pid_ > 0) {
        ::kill(pid_, SIGTERM);
        ::waitpid(pid_, nullptr, 0);
        pid_ = -1;
      }
    }
    why_ = "Xvfb did not start on any free display";
  }
  pid_t pid_ = -1;
  bool ok_ = false;
  std::string why_;
};

}  // namespace lensroom::test
