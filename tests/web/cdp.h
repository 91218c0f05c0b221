#pragma once
// A headless Chromium driven over the DevTools protocol (CDP) through its debugging pipe
// (--remote-debugging-pipe: commands in on fd 3, replies and events out on fd 4, each a JSON
// text ended by a NUL), for the browser viewer's tests. Debian's `chromium`; nothing downloaded.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace lensroom::test {

class Chromium {
 public:
  // Starts the browser with pages of width x height CSS pixels and an empty profile; `extraArgs`
  // go on its command line.
  Chromium(int width, int height, const std::vector<std::string>& extraArgs = {})
      : width_(width), height_(height) {
    profile_ =
        std::filesystem::temp_directory_path() /
        ("lensroom-chromium-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++));
    std::filesystem::create_directories(profile_);
    const char* exe = std::getenv("LENSROOM_CHROMIUM");
    const std::string browser = exe ? exe : "/usr/bin/chromium";
    if (!std::filesystem::exists(browser))
      throw std::runtime_error(browser + " not found: ./lensroom setup installs Debian's chromium");
    int toBrowser[2], fromBrowser[2];
    if (::pipe(toBrowser) != 0 || ::pipe(fromBrowser) != 0) throw std::runtime_error("pipe");
    std::vector<std::string> args = {
        browser,
        "--headless",
        "--remote-debugging-pipe",
        "--user-data-dir=" + profile_.string(),
        "--window-size=" + std::to_string(width) + "," + std::to_string(height),
        "--force-device-scale-factor=1",
        "--no-first-run",
        "--no-default-browser-check",
        "--disable-gpu",
        "--disable-extensions",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--password-store=basic",
        "--use-mock-keychain",
        "about:blank"};
    args.insert(args.end() - 1, extraArgs.begin(), extraArgs.end());
    if (::geteuid() == 0) args.insert(args.begin() + 1, "--no-sandbox");  // root cannot sandbox
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string log = (profile_ / "chromium.log").string();
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(toBrowser[0], 3);
      ::dup2(fromBrowser[1], 4);
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      if (fd >= 0) {
        ::dup2(fd, 1);
        ::dup2(fd, 2);
      }
      for (int i = 5; i < 1024; ++i) ::close(i);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(toBrowser[0]);
    ::close(fromBrowser[1]);
    out_ = toBrowser[1];
    in_ = fromBrowser[0];
    reader_ = std::thread([this] { readLoop(); });
    call("Browser.getVersion");
  }

  ~Chromium() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(out_);
    if (reader_.joinable()) reader_.join();
    ::close(in_);
    std::error_code ec;
    std::filesystem::remove_all(profile_, ec);
  }
  Chromium(const Chromium&) = delete;
  Chromium& operator=(const Chromium&) = delete;

  // Sends a command (to a page when `session` is given) and waits for its reply; throws on an
  // error reply or when no reply comes within `timeout`.
  nlohmann::json call(const std::string& method, nlohmann::json params = nlohmann::json::object(),
                      const std::string& session = "",
                      std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    const int id = ++nextId_;
    nlohmann::json m = {{"id", id}, {"method", method}, {"params", std::move(params)}};
    if (!session.empty()) m["sessionId"] = session;
    const std::string text = m.dump() + '\0';
    for (std::size_t done = 0; done < text.size();) {
      const ssize_t n = ::write(out_, text.data() + done, text.size() - done);
      if (n <= 0) throw std::runtime_error("chromium: the pipe closed");
      done += static_cast<std::size_t>(n);
    }
    std::unique_lock<std::mutex> lock(mutex_);
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      for (auto it = replies_.begin(); it != replies_.end(); ++it) {
        if ((*it)["id"] != id) continue;
        nlohmann::json r = std::move(*it);
        replies_.erase(it);
        if (r.contains("error")) throw std::runtime_error(method + ": " + r["error"].dump());
        return r.value("result", nlohmann::json::object());
      }
      if (closed_) throw std::runtime_error("chromium exited (see " + logPath() + ")");
      if (cv_.wait_until(lock, end) == std::cv_status::timeout)
        throw std::runtime_error(method + ": no reply from chromium");
    }
  }

  // Opens a page at `url`; returns its CDP session id.
  std::string open(const std::string& url) {
    const std::string target = call("Target.createTarget", {{"url", "about:blank"}})["targetId"];
    const std::string s =
        call("Target.attachToTarget", {{"targetId", target}, {"flatten", true}})["sessionId"];
    // The page's viewport exactly (a window has a minimum width and browser chrome).
    call("Emulation.setDeviceMetricsOverride",
         {{"width", width_}, {"height", height_}, {"deviceScaleFactor", 1}, {"mobile", false}}, s);
    call("Runtime.enable", {}, s);
    call("Page.enable", {}, s);
    call("Page.navigate", {{"url", url}}, s);
    return s;
  }

  // Evaluates a JavaScript expression in the page (promises awaited) and returns its value.
  nlohmann::json eval(const std::string& session, const std::string& expression) {
    const nlohmann::json r = call(
        "Runtime.evaluate",
        {{"expression", expression}, {"awaitPromise", true}, {"returnByValue", true}}, session);
    if (r.contains("exceptionDetails"))
      throw std::runtime_error("in the page: " + r["exceptionDetails"].dump().substr(0, 600));
    return r["result"].value("value", nlohmann::json());
  }

  // Polls `expression` until it is true; false after `timeout`.
  bool waitFor(const std::string& session, const std::string& expression,
               std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      try {
        if (eval(session, "!!(" + expression + ")") == true) return true;
      } catch (const std::runtime_error&) {
        // Not defined yet (the page is loading).
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  // Every event received so far with this method.
  std::vector<nlohmann::json> events(const std::string& method) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<nlohmann::json> out;
    for (const auto& e : events_) {
      if (e.value("method", "") == method) out.push_back(e);
    }
    return out;
  }

  std::string logPath() const { return (profile_ / "chromium.log").string(); }

 private:
  static std::atomic<int>& counter() {
    static std::atomic<int> c{0};
    return c;
  }

  void readLoop() {
    std::string buf;
    char chunk[65536];
    for (;;) {
      const ssize_t n = ::read(in_, chunk, sizeof(chunk));
      if (n <= 0) break;
      buf.append(chunk, static_cast<std::size_t>(n));
      std::size_t zero;
      while ((zero = buf.find('\0')) != std::string::npos) {
        nlohmann::json m = nlohmann::json::parse(buf.substr(0, zero), nullptr, false);
        buf.erase(0, zero + 1);
        std::lock_guard<std::mutex> lock(mutex_);
        if (m.contains("id")) {
          replies_.push_back(std::move(m));
        } else if (m.is_object()) {
          events_.push_back(std::move(m));
          if (events_.size() > 4096) events_.pop_front();
        }
        cv_.notify_all();
      }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    cv_.notify_all();
  }

  int width_, height_;
  std::filesystem::path profile_;
  pid_t pid_ = -1;
  int out_ = -1, in_ = -1;
  std::thread reader_;
  std::atomic<int> nextId_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<nlohmann::json> replies_, events_;
  bool closed_ = false;
};

}  // namespace lensroom::test
