#pragma once
// A real PACS on loopback for the DICOMweb tests: Debian's Orthanc (1.10) with its DICOMweb plugin
// (1.7), started in a temporary directory of its own with a generated configuration (nothing read
// from /etc/orthanc): HTTP on a free loopback port only, no DICOM port, one registered user with a
// random password. Stopped with SIGTERM and waited for. Requests to its REST API go through
// libcurl.
#include <curl/curl.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <arpa/inet.h>
#include <netinet/in.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "renderer/core/io/load.h"
#include "tests/support/test_support.h"

extern char** environ;

namespace lensroom::test {

struct PacsReply {
  long status = 0;    // 0 when no answer came
  std::string body;   // the answer's body
  std::string error;  // libcurl's message when no answer came
};

// One request with HTTP Basic credentials (none when user is empty).
inline PacsReply httpRequest(const std::string& method, const std::string& url,
                             const std::string& user, const std::string& password,
                             const std::string& body = {},
                             const std::vector<std::string>& headers = {}) {
  PacsReply reply;
  CURL* h = curl_easy_init();
  if (!h) return (reply.error = "curl_easy_init failed"), reply;
  curl_slist* list = nullptr;
  for (const std::string& line : headers) list = curl_slist_append(list, line.c_str());
  char errors[CURL_ERROR_SIZE] = {};
  curl_easy_setopt(h, CURLOPT_URL, url.c_str());
  curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(h, CURLOPT_TIMEOUT, 60L);
  curl_easy_setopt(h, CURLOPT_ERRORBUFFER, errors);
  curl_easy_setopt(h, CURLOPT_HTTPHEADER, list);
  if (!user.empty()) {
    curl_easy_setopt(h, CURLOPT_USERNAME, user.c_str());
    curl_easy_setopt(h, CURLOPT_PASSWORD, password.c_str());
  }
  if (method == "POST") {
    curl_easy_setopt(h, CURLOPT_POSTFIELDS, body.data());
    curl_easy_setopt(h, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(body.size()));
  } else if (method != "GET") {
    curl_easy_setopt(h, CURLOPT_CUSTOMREQUEST, method.c_str());
  }
  curl_easy_setopt(
      h, CURLOPT_WRITEFUNCTION, +[](char* p, std::size_t s, std::size_t n, void* out) {
        static_cast<std::string*>(out)->append(p, s * n);
        return s * n;
      });
  curl_easy_setopt(h, CURLOPT_WRITEDATA, &reply.body);
  const CURLcode rc = curl_easy_perform(h);
  if (rc == CURLE_OK)
    curl_easy_getinfo(h, CURLINFO_RESPONSE_CODE, &reply.status);
  else
    reply.error = errors[0] ? errors : curl_easy_strerror(rc);
  curl_slist_free_all(list);
  curl_easy_cleanup(h);
  return reply;
}

class Orthanc {
 public:
  static constexpr const char* kBinary = "/usr/sbin/Orthanc";
  static constexpr const char* kDicomWebPlugin = "/usr/lib/orthanc/libOrthancDicomWeb.so.1.7";
  static bool available() {
    return std::filesystem::exists(kBinary) && std::filesystem::exists(kDicomWebPlugin);
  }

  // Starts Orthanc and waits until GET /system answers; throws std::runtime_error naming its log.
  Orthanc() {
    std::string tmpl =
        (std::filesystem::temp_directory_path() / "lensroom-orthanc-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed for Orthanc's directory");
    dir_ = tmpl;
    std::random_device rd;
    for (int i = 0; i < 3; ++i) password_ += fmt::format("{:08x}", rd());
    port_ = freePort();
    const nlohmann::json config = {{"Name", "lensroom-test"},
                                   {"StorageDirectory", (dir_ / "db").string()},
                                   {"IndexDirectory", (dir_ / "db").string()},
                                   {"HttpServerEnabled", true},
                                   {"HttpPort", port_},
                                   {"HttpThreadsCount", 4},
                                   {"HttpDescribeErrors", true},
                                   {"HttpCompressionEnabled", false},
                                   {"DicomServerEnabled", false},
                                   {"RemoteAccessAllowed", false},
                                   {"AuthenticationEnabled", true},
                                   {"RegisteredUsers", {{kUser, password_}}},
                                   {"DicomModalities", nlohmann::json::object()},
                                   {"OrthancPeers", nlohmann::json::object()},
                                   {"LuaScripts", nlohmann::json::array()},
                                   {"ExecuteLuaEnabled", false},
                                   {"SaveJobs", false},
                                   {"ConcurrentJobs", 1},
                                   {"StorageCompression", false},
                                   {"Plugins", {kDicomWebPlugin}},
                                   {"DicomWeb",
                                    {{"Enable", true},
                                     {"Root", "/dicom-web/"},
                                     {"EnableWado", false},
                                     {"Servers", nlohmann::json::object()}}}};
    std::ofstream(dir_ / "orthanc.json") << config.dump(2);
    log_ = dir_ / "orthanc.log";

    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    const std::string configPath = (dir_ / "orthanc.json").string();
    char* argv[] = {const_cast<char*>(kBinary), const_cast<char*>(configPath.c_str()), nullptr};
    const int rc = ::posix_spawn(&pid_, kBinary, &actions, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) {
      pid_ = -1;
      throw std::runtime_error(fmt::format("cannot start {}: {}", kBinary, std::strerror(rc)));
    }
    // Ready when GET /system answers (Orthanc opens its port after loading its plugins).
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (true) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error(
            fmt::format("Orthanc exited before it answered (status {}); its log {}:\n{}", status,
                        log_.string(), logText()));
      }
      if (httpRequest("GET", rest("/system"), kUser, password_).status == 200) break;
      if (std::chrono::steady_clock::now() > deadline) {
        stop();
        throw std::runtime_error(fmt::format(
            "Orthanc did not answer GET /system on port {} within 60 s; its log {}:\n{}", port_,
            log_.string(), logText()));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  ~Orthanc() {
    stop();
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  Orthanc(const Orthanc&) = delete;
  Orthanc& operator=(const Orthanc&) = delete;

  static constexpr const char* kUser = "lensroom";
  const std::string& password() const { return password_; }
  int port() const { return port_; }
  std::string hostPort() const { return fmt::format("127.0.0.1:{}", port_); }
  std::string rest(const std::string& path) const {
    return fmt::format("http://127.0.0.1:{}{}", port_, path);
  }
  // The DICOMweb root as Lensroom names it.
  std::string dicomweb() const { return fmt::format("dicomweb://127.0.0.1:{}/dicom-web", port_); }
  DicomwebCredential credential() const { return {dicomweb(), kUser, password_, ""}; }
  PacsReply get(const std::string& path) const {
    return httpRequest("GET", rest(path), kUser, password_);
  }
  PacsReply post(const std::string& path, const std::string& body) const {
    return httpRequest("POST", rest(path), kUser, password_, body);
  }

  // POST /instances: one DICOM file in; returns Orthanc's ID for it, throws when refused.
  std::string upload(const std::filesystem::path& file) const {
    const PacsReply r = post("/instances", readFile(file));
    if (r.status != 200)
      throw std::runtime_error(fmt::format("Orthanc refused {} (HTTP {}, {}): {}", file.string(),
                                           r.status, r.error, r.body));
    const auto answer = nlohmann::json::parse(r.body);
    return answer.at("ID").get<std::string>();
  }
  // Every regular file under `dir`.
  void uploadAll(const std::filesystem::path& dir) const {
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
      if (e.is_regular_file()) upload(e.path());
  }

  std::string logText() const {
    const std::string all = readFile(log_);
    return all.size() > 4000 ? all.substr(all.size() - 4000) : all;
  }

 private:
  void stop() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
  }

  std::filesystem::path dir_, log_;
  std::string password_;
  int port_ = 0;
  pid_t pid_ = -1;
};

}  // namespace lensroom::test
