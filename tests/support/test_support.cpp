#include "tests/support/test_support.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>

namespace lensroom::test {

std::filesystem::path sourceDir() {
  if (const char* d = std::getenv("LENSROOM_SOURCE_DIR")) return d;
  return std::filesystem::current_path();
}

std::filesystem::path sharedData(const std::string& relative) {
  std::filesystem::path p = sourceDir().parent_path() / "shared" / "data" / relative;
  std::error_code ec;
  return std::filesystem::exists(p, ec) ? p : std::filesystem::path();
}

std::filesystem::path artifactDir(const std::string& testName) {
  const char* b = std::getenv("LENSROOM_ARTIFACT_DIR");
  std::filesystem::path dir =
      b != nullptr ? std::filesystem::path(b) : sourceDir() / "build" / "test-artifacts";
  dir /= testName;
  std::filesystem::create_directories(dir);
  return dir;
}

bool inCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::strcmp(ci, "true") == 0;
}

// (std::istreambuf_iterator trips GCC 12's -Wnull-dereference at -O3.)
std::string readFile(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary | std::ios::ate);
  if (!f) return "";
  std::string s(static_cast<std::size_t>(f.tellg()), '\0');
  f.seekg(0);
  f.read(s.data(), static_cast<std::streamsize>(s.size()));
  return s;
}

int freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t len = sizeof(a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

}  // namespace lensroom::test
