// The server URL of the command line: ws:// or wss://, a host name, an IPv4 address or an IPv6
// address in brackets, an optional port and path; anything else is refused with a reason.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/session.h"
#include "tests/client/fake_ws_server.h"
#include "tests/support/test_support.h"

namespace lensroom::client {
namespace {

TEST(ClientServerUrl, HostsPortsAndPathsIncludingIpv6Literals) {
  auto u = parseServerUrl("ws://[::1]:9000/x");
  ASSERT_TRUE(u);
  EXPECT_FALSE(u->tls);
  EXPECT_EQ(u->host, "::1") << "the address without its brackets, as getaddrinfo takes it";
  EXPECT_EQ(u->port, 9000);
  EXPECT_EQ(u->path, "/x");

  u = parseServerUrl("wss://[fe80::1]");
  ASSERT_TRUE(u);
  EXPECT_TRUE(u->tls);
  EXPECT_EQ(u->host, "fe80::1");
  EXPECT_EQ(u->port, 443);
  EXPECT_EQ(u->path, "/");

  u = parseServerUrl("ws://host");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->host, "host");
  EXPECT_EQ(u->port, 8610);
  EXPECT_EQ(u->path, "/");

  u = parseServerUrl("ws://10.0.0.2:8611/lensroom");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->host, "10.0.0.2");
  EXPECT_EQ(u->port, 8611);
  EXPECT_EQ(u->path, "/lensroom");
}

TEST(ClientServerUrl, RefusesWhatIsNoServerUrl) {
  std::string why;
  EXPECT_FALSE(parseServerUrl("ws://host:0", &why));
  EXPECT_EQ(why, "not a port number: 0");
  EXPECT_FALSE(parseServerUrl("ws://host:65536", &why));
  EXPECT_FALSE(parseServerUrl("ws://host:80x", &why));
  EXPECT_EQ(why, "not a port number: 80x");
  EXPECT_FALSE(parseServerUrl("ws://[::1", &why));
  EXPECT_NE(why.find("no closing ]"), std::string::npos) << why;
  EXPECT_FALSE(parseServerUrl("ws://[::1]x", &why));
  EXPECT_FALSE(parseServerUrl("ws://[not-an-address]:9000", &why));
  EXPECT_NE(why.find("not an IPv6 address"), std::string::npos) << why;
  EXPECT_FALSE(parseServerUrl("ws://[]:9000", &why));
  EXPECT_FALSE(parseServerUrl("ws://::1:9000", &why)) << "an IPv6 address needs its brackets";
  EXPECT_FALSE(parseServerUrl("http://host", &why));
  EXPECT_EQ(why, "the server URL must start with ws:// or wss:// (http://host)");
  EXPECT_FALSE(parseServerUrl("ws://", &why));
  EXPECT_EQ(why, "no host in ws://");
  EXPECT_FALSE(parseServerUrl("ws://:9000/x", &why));
  EXPECT_EQ(why, "no host in ws://:9000/x");
}

bool haveIpv6Loopback() {
  const int fd = ::socket(AF_INET6, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_in6 a{};
  a.sin6_family = AF_INET6;
  a.sin6_addr = in6addr_loopback;
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

TEST(ClientServerUrl, AnIpv6UrlConnects) {
  if (!haveIpv6Loopback()) LENSROOM_SKIP_OR_FAIL_IN_CI("no IPv6 loopback on this machine");
  const nlohmann::json welcome = {
      {"type", "welcome"},
      {"you", {{"id", "rad"}, {"name", "R"}, {"role", "radiologist"}, {"view", 1}}},
      {"views", {{{"id", 1}, {"name", "rad"}}}}};
  test::FakeServer srv({test::textMessage(welcome.dump())});
  ASSERT_GT(srv.port(), 0);
  std::string why;
  const auto u = parseServerUrl("ws://[::1]:" + std::to_string(srv.port()) + "/", &why);
  ASSERT_TRUE(u) << why;
  SessionOptions o;
  o.url = *u;
  o.token = "token-radiologist-0001";
  ClientSession s(o);
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::seconds(20);  // never asserted as a duration
  while (s.link() != Link::Connected && std::chrono::steady_clock::now() < end)
    s.poll(std::chrono::milliseconds(5));
  EXPECT_EQ(s.link(), Link::Connected) << s.linkText();
  EXPECT_EQ(s.selfId(), "rad");
}

}  // namespace
}  // namespace lensroom::client
