// The deploy kit's nginx site (deploy/nginx/) in front of a real server, on loopback with Debian's
// nginx and a throwaway certificate: the native client and the browser viewer reach a case over
// TLS at its own path, and health and metrics paths are not served to the public side.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>

#include "tests/server/ws_test_util.h"
#include "tests/support/shell.h"
#include "tests/support/test_support.h"
#include "tests/web/cdp.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// nginx with the deploy kit's site and one case, in a directory of its own.
class Nginx {
 public:
  Nginx(const fs::path& dir, const CertPair& cert, const std::string& caseName, int casePort)
      : dir_(dir), port_(freePort()) {
    const fs::path kit = sourceDir() / "deploy/nginx/lensroom-nginx.sh";
    fs::create_directories(dir / "cases");
    int st = -1;
    const std::string site =
        runCommand(kit.string() + " site localhost " + cert.cert.string() + " " +
                       cert.key.string() + " 127.0.0.1:" + std::to_string(port_) + " " +
                       (dir / "cases").string() + " > " + (dir / "site.conf").string(),
                   &st);
    EXPECT_EQ(st, 0) << site;
    const std::string one =
        runCommand(kit.string() + " case " + caseName + " " + std::to_string(casePort) + " > " +
                       (dir / "cases" / (caseName + ".conf")).string(),
                   &st);
    EXPECT_EQ(st, 0) << one;
    const std::string d = dir.string();
    std::ofstream(dir / "nginx.conf")
        << "worker_processes 1;\npid " << d << "/nginx.pid;\nerror_log " << d
        << "/error.log;\ndaemon off;\nevents {}\nhttp {\n  access_log off;\n"
        << "  client_body_temp_path " << d << "/body;\n  proxy_temp_path " << d << "/proxy;\n"
        << "  fastcgi_temp_path " << d << "/fastcgi;\n  uwsgi_temp_path " << d << "/uwsgi;\n"
        << "  scgi_temp_path " << d << "/scgi;\n  include " << d << "/site.conf;\n}\n";
    const std::string test =
        runCommand("/usr/sbin/nginx -t -p " + d + " -c " + d + "/nginx.conf", &st);
    EXPECT_EQ(st, 0) << test;
    pid_ = ::fork();
    if (pid_ == 0) {
      const std::string conf = d + "/nginx.conf";
      ::execl("/usr/sbin/nginx", "nginx", "-p", d.c_str(), "-c", conf.c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    for (int k = 0; k < 100; ++k) {
      const int fd = rawConnect(port_);
      if (fd >= 0) {
        ::close(fd);
        return;
      }
      std::this_thread::sleep_for(50ms);
    }
    ADD_FAILURE() << "nginx did not listen on " << port_;
  }
  ~Nginx() {
    if (pid_ > 0) {
      ::kill(pid_, SIGQUIT);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  int port() const { return port_; }

 private:
  fs::path dir_;
  int port_;
  pid_t pid_ = -1;
};

TEST(NginxSite, TheClientAndTheBrowserViewerReachACaseOverTlsAtItsPath) {
  ASSERT_TRUE(fs::exists("/usr/sbin/nginx")) << "./lensroom setup installs Debian's nginx";
  const fs::path dir = fs::temp_directory_path() / ("lensroom-nginx-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const CertPair cert = makeCert(dir, "site");
  auto srv = startServer();
  Nginx nginx(dir, cert, "case-17", srv->port());

  // The native client: wss through nginx to the case's path, frames back.
  client::WsOptions o;
  o.port = nginx.port();
  o.tls = true;
  o.caFile = cert.cert.string();
  o.path = "/case/case-17/";
  TestClient rad(o);
  ASSERT_TRUE(rad.ok());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  EXPECT_TRUE(rad.waitFrame([](const Frame&) { return true; })) << "no frame through nginx";

  // The browser viewer at https://127.0.0.1:PORT/case/case-17/, its socket wss at the same path.
  Chromium browser(320, 240, {"--ignore-certificate-errors"});
  const std::string base = "https://127.0.0.1:" + std::to_string(nginx.port()) + "/case/case-17/";
  const std::string page = browser.open(base + "#token=token-surgeon-00000001");
  ASSERT_TRUE(browser.waitFor(page,
                              "window.lensroom && window.lensroom.session.frameOf('self') && "
                              "window.lensroom.session.frameOf('self').count > 0"))
      << "no frame in the browser through nginx (" << dir << "/error.log)";
  EXPECT_EQ(browser.eval(page, "window.lensroom.session.url"),
            "wss://127.0.0.1:" + std::to_string(nginx.port()) + "/case/case-17/");
  // Health and metrics are not served to the public side; other paths are nothing.
  auto status = [&](const std::string& path) {
    return browser.eval(page, "fetch('" + path + "').then((r) => r.status)").get<int>();
  };
  EXPECT_EQ(status("/case/case-17/app.js"), 200);
  EXPECT_EQ(status("/case/case-17/metrics"), 404);  // the instance itself serves it (below)
  EXPECT_EQ(status("/case/case-17/healthz"), 404);
  EXPECT_EQ(status("/case/other/"), 404);
  EXPECT_EQ(status("/"), 404);
  {
    const int m = rawConnect(srv->port());
    rawWrite(m, "GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
    EXPECT_NE(rawReadAll(m, 2000ms).find("lensroom_connections"), std::string::npos);
    ::close(m);
  }
  // The proxy passes the browser's Host on, so a page of another origin is still refused by the
  // server behind it.
  const int fd = rawConnect(srv->port());
  rawWrite(fd,
           "GET / HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(nginx.port()) +
               "\r\nConnection: Upgrade\r\nUpgrade: websocket\r\nOrigin: https://evil.example\r\n"
               "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
               "Sec-WebSocket-Protocol: lensroom.v1\r\n\r\n");
  EXPECT_EQ(rawReadAll(fd, 1000ms).find(" 101 "), std::string::npos);
  ::close(fd);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace
}  // namespace lensroom::test
