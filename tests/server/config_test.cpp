// The server's config file: the deploy example loads, mistakes are named, tokens are generated.
#include <cstdlib>
#include <sstream>

#include <gtest/gtest.h>

#include "server/config.h"

namespace lensroom::server {
namespace {

std::string sourceDir() {
  const char* d = std::getenv("LENSROOM_SOURCE_DIR");
  return d ? d : ".";
}

TEST(Config, TheDeployExampleLoads) {
  const ServerConfig c = loadConfigFile(sourceDir() + "/deploy/lensroom.example.json");
  EXPECT_EQ(c.listenAddress, "127.0.0.1");
  EXPECT_EQ(c.port, 8610);
  ASSERT_EQ(c.users.size(), 3u);
  EXPECT_EQ(c.users[2].role, "observer");
  EXPECT_TRUE(c.users[2].token.empty());
  EXPECT_EQ(c.journalDir, "/var/lib/lensroom/journal");
  EXPECT_EQ(c.stillCodec, ServerConfig::StillCodec::Jpeg);
}

TEST(Config, MistakesNameTheirPointer) {
  auto fails = [](const char* text) {
    try {
      configFromJson(nlohmann::json::parse(text));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(fails(R"({"listen":{"port":70000}})").rfind("/listen/port:", 0), 0u);
  EXPECT_EQ(fails(R"({"limit":{}})").rfind("/limit:", 0), 0u);
  EXPECT_EQ(fails(R"({"users":[{"id":"a","role":"janitor"}]})").rfind("/users/0/role:", 0), 0u);
  EXPECT_EQ(fails(R"({"users":[{"id":"a","role":"surgeon","token":"short"}]})")
                .rfind("/users/0/token:", 0),
            0u);
  EXPECT_EQ(fails(R"({"renderer":"vulkan"})").rfind("/renderer:", 0), 0u);
  EXPECT_EQ(fails(R"({"frames":{"still_codec":"webp"}})"),
            "/frames/still_codec: \"webp\" is not one of jpeg, jpeg100, png");
  for (const char* name : {"jpeg", "jpeg100", "png"}) {
    const auto doc = nlohmann::json{{"frames", {{"still_codec", name}}}};
    EXPECT_STREQ(stillCodecName(configFromJson(doc).stillCodec), name);
  }
}

TEST(Config, MissingUsersAndTokensAreGeneratedAndPrinted) {
  ServerConfig c;
  std::ostringstream log;
  completeUsers(c, log);
  ASSERT_EQ(c.users.size(), 3u);
  for (const auto& u : c.users) {
    EXPECT_EQ(u.token.size(), 32u);  // 128 bits in hex
    EXPECT_NE(log.str().find(u.token), std::string::npos);
  }
  EXPECT_NE(c.users[0].token, c.users[1].token);
}

}  // namespace
}  // namespace lensroom::server
