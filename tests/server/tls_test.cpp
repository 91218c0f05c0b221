// TLS end to end on loopback: a throwaway self-signed certificate made at test time with the
// openssl command, the real server with it, and the real client connection (client/ws_connection)
// over wss:// trusting that certificate; untrusted and plain clients are refused while the server
// stays up for others; config mistakes are refused at start naming the member; ALPN never
// negotiates HTTP/2.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "server/tls.h"
#include "tests/support/shell.h"
#include "ws_test_util.h"

// LeakSanitizer: OpenSSL's process-wide state, set up by lws's global TLS init, is never freed.
// It is a constant 36 KB per process (measured: the same with one TLS connection as with six),
// not memory that grows with connections, so it is not reported; leaks of our own code still are.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:libcrypto.so.3\nleak:libssl.so.3\n";
}

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class Tls : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("lensroom-tls-test-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    good_ = makeCert(dir_, "good");
    other_ = makeCert(dir_, "other");
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static server::ServerConfig tlsConfig() {
    server::ServerConfig c = testConfig();
    c.tlsCert = good_.cert.string();
    c.tlsKey = good_.key.string();
    return c;
  }
  static client::WsOptions wss(int port, const fs::path& ca) {
    client::WsOptions o;
    o.port = port;
    o.tls = true;
    o.caFile = ca.string();
    return o;
  }
  static std::string connectError(const client::WsOptions& o) {
    std::string err;
    auto c = client::WsConnection::connect(o, kWait, &err);
    return c ? std::string("connected") : err;
  }

  static fs::path dir_;
  static CertPair good_, other_;
};
fs::path Tls::dir_;
CertPair Tls::good_, Tls::other_;

TEST_F(Tls, TrustingClientAuthenticatesAndGetsFrames) {
  auto srv = startServer(tlsConfig());
  TestClient rad(wss(srv->port(), good_.cert));
  ASSERT_TRUE(rad.ok());
  const json w = rad.hello("token-radiologist-0001");
  EXPECT_EQ(w["you"]["role"], "radiologist");
  rad.send({{"type", "trace"}, {"enabled", false}});
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  const auto f = rad.waitFrame([](const Frame& fr) { return fr.header.viewId == 1; });
  ASSERT_TRUE(f);
  EXPECT_EQ(f->header.codec, protocol::Codec::Jpeg);
  EXPECT_GT(f->jpeg.size(), 100u);
}

TEST_F(Tls, UntrustedAndPlainClientsAreRefusedAndOthersCarryOn) {
  auto srv = startServer(tlsConfig());
  // Trusting another certificate: the handshake fails, saying it is the certificate.
  const std::string untrusted = connectError(wss(srv->port(), other_.cert));
  EXPECT_NE(untrusted, "connected");
  EXPECT_NE(untrusted.find("certificate"), std::string::npos) << untrusted;
  // The system store does not hold a throwaway certificate either.
  client::WsOptions system = wss(srv->port(), "");
  EXPECT_NE(connectError(system), "connected");
  // Plain ws:// to the TLS port: refused, no crash.
  client::WsOptions plain;
  plain.port = srv->port();
  EXPECT_NE(connectError(plain), "connected");
  // A CA file that does not exist is named.
  const std::string missing = connectError(wss(srv->port(), dir_ / "no-such-ca.pem"));
  EXPECT_NE(missing.find("no-such-ca.pem"), std::string::npos) << missing;
  // The server is up for everybody else.
  TestClient sur(wss(srv->port(), good_.cert));
  ASSERT_TRUE(sur.ok());
  sur.hello("token-surgeon-00000001");
}

TEST_F(Tls, AlpnNeverNegotiatesHttp2) {
  auto srv = startServer(tlsConfig());
  const std::string base = "openssl s_client -connect 127.0.0.1:" + std::to_string(srv->port()) +
                           " -CAfile " + good_.cert.string() + " -verify_return_error";
  // A client offering h2 first gets http/1.1 (the positive control: ALPN is answered at all).
  const std::string both = runCommand(base + " -alpn h2,http/1.1 </dev/null");
  EXPECT_NE(both.find("ALPN protocol: http/1.1"), std::string::npos) << both;
  // A client offering only h2 gets no h2 (no ALPN, or the handshake refused).
  const std::string h2 = runCommand(base + " -alpn h2 </dev/null");
  EXPECT_EQ(h2.find("ALPN protocol: h2"), std::string::npos) << h2;
  TestClient c(wss(srv->port(), good_.cert));
  ASSERT_TRUE(c.ok());
  c.hello("token-observer-0000001");
}

TEST_F(Tls, ConfigMistakesAreRefusedAtStartNamingTheMember) {
  auto startError = [](server::ServerConfig c) -> std::string {
    try {
      startServer(c);
    } catch (const server::ConfigError& e) {
      return e.what();
    }
    return "started";
  };
  auto startsWith = [](const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; };
  // In the file: a certificate without its key, and empty names.
  auto parseError = [](const char* text) -> std::string {
    try {
      server::configFromJson(json::parse(text));
    } catch (const server::ConfigError& e) {
      return e.what();
    }
    return "accepted";
  };
  EXPECT_TRUE(startsWith(parseError(R"({"tls":{"cert":"c.pem"}})"), "/tls/key:"))
      << parseError(R"({"tls":{"cert":"c.pem"}})");
  EXPECT_TRUE(startsWith(parseError(R"({"tls":{"cert":"","key":"k.pem"}})"), "/tls/cert:"));
  // At start: an unreadable file, a file that is no certificate, a key of another certificate.
  server::ServerConfig c = tlsConfig();
  c.tlsCert = (dir_ / "missing.pem").string();
  std::string e = startError(c);
  EXPECT_TRUE(startsWith(e, "/tls/cert: cannot read")) << e;
  c = tlsConfig();
  c.tlsKey = (dir_ / "missing-key.pem").string();
  e = startError(c);
  EXPECT_TRUE(startsWith(e, "/tls/key: cannot read")) << e;
  const fs::path junk = dir_ / "junk.pem";
  std::ofstream(junk) << "not a certificate\n";
  c = tlsConfig();
  c.tlsCert = junk.string();
  e = startError(c);
  EXPECT_TRUE(startsWith(e, "/tls/cert:") && e.find("not a PEM certificate") != std::string::npos)
      << e;
  c = tlsConfig();
  c.tlsKey = good_.cert.string();  // a certificate where the key should be
  e = startError(c);
  EXPECT_TRUE(startsWith(e, "/tls/key:") &&
              e.find("not an unencrypted PEM private key") != std::string::npos)
      << e;
  c = tlsConfig();
  c.tlsKey = other_.key.string();
  e = startError(c);
  EXPECT_TRUE(startsWith(e, "/tls/key:") &&
              e.find("is not the key of the certificate") != std::string::npos)
      << e;
}

}  // namespace
}  // namespace lensroom::test
