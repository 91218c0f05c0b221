// The server's one logger (server/log.h): one format for our lines, the audit lines and
// libwebsockets' own, levels that filter, against a real server.
#include <gtest/gtest.h>

#include <regex>
#include <sstream>

#include <spdlog/sinks/ostream_sink.h>

#include "server/audit.h"
#include "server/log.h"
#include "tests/server/ws_test_util.h"

namespace lensroom::test {
namespace {

struct Captured {
  std::ostringstream out;
  Captured() { server::setLogSink(std::make_shared<spdlog::sinks::ostream_sink_mt>(out)); }
  ~Captured() {
    server::setLogSink(nullptr);
    server::setLogLevel(spdlog::level::info);
  }
  std::vector<std::string> lines() const {
    std::vector<std::string> v;
    std::istringstream in(out.str());
    for (std::string l; std::getline(in, l);) v.push_back(l);
    return v;
  }
};

TEST(Log, OneFormatForOurLinesTheAuditAndLibwebsockets) {
  Captured c;
  server::setLogLevel(spdlog::level::info);
  {
    auto srv = startServer();
    TestClient rad(srv->port());
    rad.hello("token-radiologist-0001");
    // Headers far beyond the header buffer: libwebsockets says so in its own words.
    const int fd = rawConnect(srv->port());
    rawWrite(
        fd, upgradeRequest("Upgrade: websocket\r\nX-Big: " + std::string(64 * 1024, 'a') + "\r\n"));
    rawReadAll(fd, 2000ms);
    ::close(fd);
  }
  const std::regex line(
      R"(^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z (trace|debug|info |warn |error|critical) .+$)");
  bool auth = false, lws = false;
  for (const auto& l : c.lines()) {
    EXPECT_TRUE(std::regex_match(l, line)) << l;
    auth = auth || l.find(" info  audit auth peer=127.0.0.1 ") != std::string::npos;
    lws = lws || l.find(" lws: ") != std::string::npos;
    EXPECT_EQ(l.find("token-radiologist"), std::string::npos) << l;
  }
  EXPECT_TRUE(auth) << c.out.str();
  EXPECT_TRUE(lws) << c.out.str();
}

TEST(Log, TheLevelFilters) {
  Captured c;
  server::setLogLevel(spdlog::level::warn);
  server::audit("test_event", {{"k", "v"}});  // info: filtered
  server::logger().error("an error {}", 7);
  const auto lines = c.lines();
  ASSERT_EQ(lines.size(), 1u) << c.out.str();
  EXPECT_NE(lines[0].find(" error an error 7"), std::string::npos) << lines[0];
  spdlog::level::level_enum l;
  EXPECT_TRUE(server::parseLogLevel("debug", &l));
  EXPECT_EQ(l, spdlog::level::debug);
  EXPECT_TRUE(server::parseLogLevel("warning", &l));
  EXPECT_EQ(l, spdlog::level::warn);
  EXPECT_FALSE(server::parseLogLevel("loud", &l));
}

}  // namespace
}  // namespace lensroom::test
