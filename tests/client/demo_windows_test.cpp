// `./lensroom demo` with a display, tried as a new user would under an Xvfb of the test's own:
// deploy/demo.sh starts the server on the default scene, prints the URL and the tokens, opens the
// meeting-room window and a window per role, every client connects, and Ctrl-C (SIGINT to the
// foreground process group) stops the server and every window.
#include <dirent.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <regex>
#include <thread>

#include <gtest/gtest.h>

#include "tests/client/xvfb_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

// Processes whose command line mentions `needle` (the demo's unique server URL).
int processesMentioning(const std::string& needle) {
  int n = 0;
  DIR* d = ::opendir("/proc");
  if (!d) return 0;
  while (dirent* e = ::readdir(d)) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    // /proc files say they are empty: read them to the end.
    std::ifstream f(fs::path("/proc") / e->d_name / "cmdline");
    std::string cmd, arg;
    while (std::getline(f, arg, '\0')) cmd += arg + " ";
    if (cmd.find(needle) != std::string::npos) ++n;
  }
  ::closedir(d);
  return n;
}

TEST(DemoWindows, ServerRoomAndAWindowPerRoleStartAndCtrlCStopsThemAll) {
  const fs::path bin = fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin";
  ASSERT_TRUE(fs::exists(bin / "lensroom-client") && fs::exists(bin / "lensroom-serve")) << bin;
  if (!fs::exists(sourceDir() / "data/default/ch2.nii.gz") ||
      !fs::exists(sourceDir() / "data/default/ch2bet.nii.gz")) {
    LENSROOM_SKIP_OR_FAIL_IN_CI(
        "data/default is not prepared (deploy/prepare-data.sh): no default scene");
  }
  std::string why;
  if (!Xvfb::ensure(&why)) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display: " + why);
  const fs::path log =
      fs::temp_directory_path() / ("lensroom-demo-windows-" + std::to_string(::getpid()) + ".txt");
  const std::string script = (sourceDir() / "deploy/demo.sh").string(), binDir = bin.string(),
                    logPath = log.string();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);  // the demo's own process group, as a terminal's foreground job
    FILE* f = std::fopen(logPath.c_str(), "w");
    if (f) {
      ::dup2(::fileno(f), STDOUT_FILENO);
      ::dup2(::fileno(f), STDERR_FILENO);
    }
    ::signal(SIGINT, SIG_DFL);
    ::execl("/bin/bash", "bash", script.c_str(), binDir.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ASSERT_GT(pid, 0);
  ::setpgid(pid, pid);
  // Waits of up to a minute (the server loads the head first); never asserted as durations.
  std::string out;
  for (int i = 0; i < 600 && count(out, "lensroom-client: connected as ") < 3; ++i) {
    std::this_thread::sleep_for(100ms);
    out = readFile(log);
    if (::waitpid(pid, nullptr, WNOHANG) == pid) break;
  }
  std::smatch m;
  const bool hasUrl =
      std::regex_search(out, m, std::regex("demo: server (ws://127\\.0\\.0\\.1:[0-9]+/)"));
  const std::string url = hasUrl ? m[1].str() : "";
  EXPECT_TRUE(hasUrl) << out;
  EXPECT_TRUE(std::regex_search(
      out, std::regex("radiologist [0-9a-f]{16,}  surgeon [0-9a-f]{16,}  observer [0-9a-f]{16,}")))
      << "the tokens are printed:\n"
      << out;
  for (const char* who :
       {"radiologist (radiologist)", "surgeon (surgeon)", "observer (observer)"}) {
    EXPECT_NE(out.find(std::string("connected as ") + who), std::string::npos) << who << ":\n"
                                                                               << out;
  }
  EXPECT_EQ(out.find("server error"), std::string::npos) << "no client is refused anything:\n"
                                                         << out;
  if (!url.empty()) {
    EXPECT_EQ(processesMentioning(url.substr(0, url.size() - 1)), 3) << "three windows";
  }

  ::kill(-pid, SIGINT);  // Ctrl-C
  int status = 0;
  bool exited = false;
  for (int i = 0; i < 300 && !exited; ++i) {
    exited = ::waitpid(pid, &status, WNOHANG) == pid;
    if (!exited) std::this_thread::sleep_for(100ms);
  }
  if (!exited) {
    ::kill(-pid, SIGKILL);
    ::waitpid(pid, &status, 0);
  }
  EXPECT_TRUE(exited) << "Ctrl-C did not stop the demo:\n" << readFile(log);
  EXPECT_NE(readFile(log).find("demo: stopped"), std::string::npos) << readFile(log);
  // Nothing is left: no window with the demo's URL, and the server stopped on the signal.
  if (!url.empty()) {
    EXPECT_EQ(processesMentioning(url.substr(0, url.size() - 1)), 0) << "a window outlived Ctrl-C";
  }
  EXPECT_NE(readFile(sourceDir() / "out/demo-server.log").find("stopping (signal"),
            std::string::npos)
      << "the server did not stop on the signal";
  fs::remove(log);
}

}  // namespace
}  // namespace lensroom::test
