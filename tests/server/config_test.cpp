// The server's config file: the deploy example loads, mistakes are named, tokens are generated.
#include <cstdlib>
#include <fstream>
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

TEST(Config, TheKubernetesCaseExampleLoads) {
  // A pod's server listens on every address, so that the probes and the service reach it.
  const ServerConfig c = loadConfigFile(sourceDir() + "/deploy/k8s/case.example.json");
  EXPECT_EQ(c.listenAddress, "0.0.0.0");
  EXPECT_EQ(c.journalDir, "/var/lib/lensroom/journal");
  ASSERT_EQ(c.users.size(), 3u);
  for (const auto& u : c.users) EXPECT_EQ(u.tokenSha256.size(), 64u) << u.id;
  EXPECT_TRUE(c.webViewer);
}

// docs/config.md names every member the parser reads: each quoted name of server/config.cpp's
// allowOnly() lists appears there in backquotes.
TEST(Config, TheReferencePageNamesEveryMember) {
  auto read = [](const std::string& rel) {
    std::ifstream f(sourceDir() + "/" + rel);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  const std::string parser = read("server/config.cpp"), page = read("docs/config.md");
  ASSERT_FALSE(page.empty());
  std::size_t names = 0;
  for (std::size_t at = parser.find("allowOnly({"); at != std::string::npos;
       at = parser.find("allowOnly({", at + 1)) {
    const std::string list = parser.substr(at, parser.find("})", at) - at);
    for (std::size_t q = list.find('"'); q != std::string::npos; q = list.find('"', q + 1)) {
      const std::size_t e = list.find('"', q + 1);
      const std::string name = list.substr(q + 1, e - q - 1);
      ++names;
      EXPECT_NE(page.find("`" + name) == std::string::npos ? page.find("." + name + "`")
                                                           : page.find("`" + name),
                std::string::npos)
          << name << " is not in docs/config.md";
      q = e;
    }
  }
  EXPECT_GT(names, 40u);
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

// The PACS section: secrets inline or from a file, never echoed in an error.
TEST(Config, DicomwebCredentialsAndTheirMistakes) {
  const std::string secretFile = ::testing::TempDir() + "/lensroom-pacs-secret";
  std::ofstream(secretFile) << "s3cret-from-file\n";
  const ServerConfig c = configFromJson(nlohmann::json::parse(
      R"({"dicomweb": {"credentials": [
            {"url_prefix": "dicomweb://pacs:8042/dicom-web", "user": "lensroom",
             "password_file": ")" +
      secretFile + R"("},
            {"url_prefix": "dicomwebs://other/dw", "bearer_token": "tok-123"}],
          "store_url": "dicomweb://pacs:8042/dicom-web", "timeout_s": 30}})"));
  ASSERT_EQ(c.dicomweb.credentials.size(), 2u);
  EXPECT_EQ(c.dicomweb.credentials[0].password, "s3cret-from-file");
  EXPECT_EQ(c.dicomweb.credentials[1].bearerToken, "tok-123");
  EXPECT_EQ(c.dicomweb.storeUrl, "dicomweb://pacs:8042/dicom-web");
  EXPECT_EQ(c.dicomweb.timeoutS, 30.0);
  EXPECT_EQ(c.patientInfoRoles.size(), 3u);
  auto fails = [](const std::string& text) {
    try {
      configFromJson(nlohmann::json::parse(text));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string both = fails(
      R"({"dicomweb":{"credentials":[{"url_prefix":"dicomweb://h/x","user":"u","password":"pw-visible","bearer_token":"tk-visible"}]}})");
  EXPECT_EQ(both.rfind("/dicomweb/credentials/0:", 0), 0u) << both;
  EXPECT_EQ(both.find("visible"), std::string::npos) << both;
  EXPECT_EQ(fails(R"({"dicomweb":{"credentials":[{"url_prefix":"dicomweb://h/x","user":"u"}]}})")
                .rfind("/dicomweb/credentials/0:", 0),
            0u);
  EXPECT_EQ(fails(R"({"dicomweb":{"store_url":"http://pacs/dicom-web"}})")
                .rfind("/dicomweb/store_url:", 0),
            0u);
  EXPECT_EQ(
      fails(
          R"({"dicomweb":{"credentials":[{"url_prefix":"x","user":"u","password_file":"/nonexistent/pw"}]}})")
          .rfind("/dicomweb/credentials/0/password_file:", 0),
      0u);
  EXPECT_EQ(
      fails(R"({"patient_info_roles":["surgeon","surgeon"]})").rfind("/patient_info_roles/1:", 0),
      0u);
  EXPECT_EQ(
      configFromJson(nlohmann::json::parse(R"({"patient_info_roles":[]})")).patientInfoRoles.size(),
      0u);
}

}  // namespace
}  // namespace lensroom::server
