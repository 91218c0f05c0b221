// The client session's reconnect policy against a real loopback port where nothing listens: each
// failed attempt waits twice as long as the one before, up to the cap, and says so.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <thread>

#include <gtest/gtest.h>

#include "client/session.h"

namespace lensroom::client {
namespace {

// A port that was free a moment ago and has nothing listening now (connect is refused at once).
int closedPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
    port = ntohs(a.sin_port);
  }
  ::close(fd);
  return port;
}

TEST(ClientSession, RetriesWithABackoffThatDoublesUpToItsCap) {
  const int port = closedPort();
  ASSERT_GT(port, 0);
  SessionOptions o;
  o.url.host = "127.0.0.1";
  o.url.port = port;
  o.token = std::string(16, 't');  // (a one-letter literal trips GCC 12's -Wrestrict at -O3)
  o.connectTimeout = std::chrono::milliseconds(2000);
  o.backoffInitial = std::chrono::milliseconds(10);
  o.backoffMax = std::chrono::milliseconds(40);
  std::vector<long> delays;
  o.log = [&](const std::string& s) {
    const auto at = s.find("next attempt in ");
    if (at != std::string::npos) delays.push_back(std::strtol(s.c_str() + at + 16, nullptr, 10));
  };
  ClientSession session(o);
  // Five failed attempts; never asserted as a duration (each is a refused loopback connect).
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (delays.size() < 5 && std::chrono::steady_clock::now() < end) {
    session.poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_EQ(delays.size(), 5u);
  EXPECT_EQ(delays, (std::vector<long>{10, 20, 40, 40, 40}));
  EXPECT_NE(session.link(), Link::Connected);
  EXPECT_NE(session.linkText().find("retry in"), std::string::npos) << session.linkText();
  EXPECT_EQ(session.connects(), 0u);
  EXPECT_EQ(session.send({{"type", "sculpt"}, {"action", "save"}}), -1)
      << "input while disconnected is dropped";
}

}  // namespace
}  // namespace lensroom::client
