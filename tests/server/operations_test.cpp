// The operators' endpoints on the server's port, over raw HTTP against a real server: /healthz,
// /readyz (the renderer up, the journal writable) and /metrics in the Prometheus text format,
// counting what a real client did.
#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <sstream>

#include "server/durable.h"
#include "server/startup.h"
#include "tests/server/journal_util.h"
#include "tests/server/ws_test_util.h"

namespace lensroom::test {
namespace {

using nlohmann::json;

HttpReply get(int port, const std::string& path) {
  return httpGet(port, path);
}

// The value of one sample line "NAME{LABELS} VALUE" of a metrics text (-1: absent).
double sample(const std::string& text, const std::string& series) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
  }
  return -1;
}

bool waitReady(int port) {
  for (int k = 0; k < 400; ++k) {
    if (get(port, "/readyz").status.find(" 200") != std::string::npos) return true;
    std::this_thread::sleep_for(25ms);
  }
  return false;
}

TEST(Operations, HealthAndReadinessAnswerOnTheServersPort) {
  auto srv = startServer();
  const HttpReply health = get(srv->port(), "/healthz");
  EXPECT_NE(health.status.find(" 200"), std::string::npos) << health.status;
  EXPECT_EQ(health.body, "ok\n");
  ASSERT_TRUE(waitReady(srv->port()));
  EXPECT_EQ(get(srv->port(), "/readyz").body, "ready\n");
  // Not through a proxy: a request that carries X-Forwarded-For came from the public side.
  for (const char* path : {"/healthz", "/readyz", "/metrics"}) {
    const int fd = rawConnect(srv->port());
    rawWrite(fd, std::string("GET ") + path +
                     " HTTP/1.1\r\nHost: x\r\nX-Forwarded-For: 203.0.113.7\r\n"
                     "Connection: close\r\n\r\n");
    const std::string r = rawReadAll(fd, 2000ms);
    EXPECT_NE(r.find(" 404"), std::string::npos) << path << ": " << r.substr(0, 40);
    EXPECT_EQ(r.find("lensroom_"), std::string::npos);
    ::close(fd);
  }
  // Only GET.
  const int fd = rawConnect(srv->port());
  rawWrite(fd,
           "POST /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
  EXPECT_NE(rawReadAll(fd, 2000ms).find(" 405"), std::string::npos);
  ::close(fd);
}

// The port while the session is prepared (lensroom-serve opens it before loading the volumes):
// alive, not ready with the reason, nothing else; then the server takes the same port over.
TEST(Operations, ThePortAnswersWhileTheSessionIsPrepared) {
  auto cfg = testConfig();
  auto starting = std::make_unique<server::StartupListener>(cfg);
  const int port = starting->port();
  ASSERT_GT(port, 0);
  starting->setStatus("loading dataset 2: brain.nii.gz");
  EXPECT_EQ(get(port, "/healthz").body, "ok\n");
  const HttpReply r = get(port, "/readyz");
  EXPECT_NE(r.status.find(" 503"), std::string::npos) << r.status;
  EXPECT_EQ(r.body, "not ready: loading dataset 2: brain.nii.gz\n");
  EXPECT_NE(get(port, "/metrics").status.find(" 503"), std::string::npos);
  EXPECT_NE(get(port, "/").status.find(" 503"), std::string::npos);
  // No WebSocket yet (a client's backoff brings it back), and no h2c either.
  for (const char* upgrade : {"websocket", "h2c"}) {
    const int fd = rawConnect(port);
    rawWrite(fd, upgradeRequest(std::string("Upgrade: ") + upgrade +
                                "\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                                "Sec-WebSocket-Version: 13\r\n"));
    EXPECT_EQ(rawReadAll(fd, 1000ms).find(" 101 "), std::string::npos) << upgrade;
    ::close(fd);
  }
  starting->close();
  cfg.port = port;
  auto srv = startServer(cfg);
  EXPECT_EQ(srv->port(), port);
  ASSERT_TRUE(waitReady(port));
  TestClient rad(port);
  rad.hello("token-radiologist-0001");
}

TEST(Operations, AJournalThatCannotSyncMakesTheServerNotReady) {
  // An observer standing in for a journal whose disk fails: the server hears it through the
  // listener every journal reports on.
  server::SyncListener listener;
  std::mutex m;
  server::InputObserver o;
  o.accept = [](const server::AcceptedInput&) { return server::InputDisposition{}; };
  o.listen = [&](server::SyncListener l) {
    std::lock_guard<std::mutex> lock(m);
    listener = std::move(l);
  };
  auto srv = std::make_unique<server::RenderServer>(
      testConfig(), server::builtinScene(16, 32),
      [] { return std::make_unique<ReferenceRenderer>(); }, o);
  srv->start();
  ASSERT_TRUE(waitReady(srv->port()));
  {
    std::lock_guard<std::mutex> lock(m);
    listener(server::SyncReport{0, std::string("fdatasync: No space left on device")});
  }
  const HttpReply r = get(srv->port(), "/readyz");
  EXPECT_NE(r.status.find(" 503"), std::string::npos) << r.status;
  EXPECT_EQ(r.body, "not ready: the journal is not writable: fdatasync: No space left on device\n");
  EXPECT_EQ(sample(get(srv->port(), "/metrics").body, "lensroom_ready"), 0);
  {
    std::lock_guard<std::mutex> lock(m);
    listener(server::SyncReport{1, std::nullopt});  // the disk is back
  }
  EXPECT_NE(get(srv->port(), "/readyz").status.find(" 200"), std::string::npos);
}

TEST(Operations, MetricsCountWhatAClientDid) {
  auto srv = startServer();
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  ASSERT_TRUE(rad.waitFrame(
      [](const Frame& f) { return (f.header.flags & protocol::kFrameFullQuality) != 0; }));
  rad.send({{"type", "take_control"}, {"target", "nobody"}, {"seq", 2}});  // unknown_target
  ASSERT_TRUE(rad.waitText([](const json& j) { return j.value("type", "") == "error"; }));
  TestClient sur(srv->port());
  sur.hello("token-surgeon-00000001");
  const HttpReply r = get(srv->port(), "/metrics");
  EXPECT_NE(r.status.find(" 200"), std::string::npos);
  EXPECT_NE(r.headers.find("text/plain; version=0.0.4"), std::string::npos) << r.headers;
  const std::string& t = r.body;
  EXPECT_EQ(sample(t, "lensroom_connections"), 2) << t;
  EXPECT_EQ(sample(t, "lensroom_users_connected{role=\"radiologist\"}"), 1);
  EXPECT_EQ(sample(t, "lensroom_users_connected{role=\"surgeon\"}"), 1);
  EXPECT_EQ(sample(t, "lensroom_users_connected{role=\"observer\"}"), 0);
  EXPECT_GE(sample(t, "lensroom_frames_rendered_total{quality=\"full\",view=\"1\"}"), 1);
  EXPECT_GE(sample(t, "lensroom_frames_sent_total{view=\"1\"}"), 1);
  EXPECT_EQ(sample(t, "lensroom_refusals_total{code=\"unknown_target\"}"), 1);
  EXPECT_EQ(sample(t, "lensroom_inputs_total{type=\"subscribe\"}"), 1);
  EXPECT_GE(sample(t, "lensroom_render_seconds_count{quality=\"full\"}"), 1);
  EXPECT_GE(sample(t, "lensroom_frame_queue_seconds_count"), 1);
  EXPECT_GT(sample(t, "lensroom_resident_memory_bytes"), 1 << 20);
  EXPECT_EQ(sample(t, "lensroom_ready"), 1);
  EXPECT_NE(t.find("lensroom_build_info{protocol=\"1\",version=\""), std::string::npos);
  // Every sample line is NAME[{LABELS}] NUMBER, and every family has its HELP and TYPE.
  std::istringstream in(t);
  std::set<std::string> typed;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("# TYPE ", 0) == 0) {
      typed.insert(line.substr(7, line.find(' ', 7) - 7));
      continue;
    }
    if (line.rfind("#", 0) == 0) continue;
    const auto space = line.rfind(' ');
    ASSERT_NE(space, std::string::npos) << line;
    std::size_t used = 0;
    const std::string v = line.substr(space + 1);
    if (v != "+Inf") {
      EXPECT_NO_THROW((void)std::stod(v, &used)) << line;
    }
    std::string name = line.substr(0, std::min(line.find('{'), space));
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      if (!typed.count(name) && name.size() > std::strlen(suffix) &&
          name.compare(name.size() - std::strlen(suffix), std::string::npos, suffix) == 0)
        name.resize(name.size() - std::strlen(suffix));
    }
    EXPECT_TRUE(typed.count(name)) << "no TYPE line before " << line;
  }
}

TEST(Operations, MetricsCountTheJournalsRecordsAndBytes) {
  const auto dir = tempDir("operations-journal");
  auto cfg = testConfig();
  cfg.journalDir = (dir / "journal").string();
  std::ostringstream log;
  auto journal = server::DurableJournal::open(cfg, server::builtinScene(16, 32), ".", log);
  auto srv = std::make_unique<server::RenderServer>(
      cfg, journal->takeSession(), journal->resumeTimeUs(),
      [] { return std::make_unique<ReferenceRenderer>(); }, journal->observer());
  srv->start();
  const double before = sample(get(srv->port(), "/metrics").body, "lensroom_journal_records_total");
  EXPECT_GE(before, 1);  // the segment's header
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
  for (int i = 0; i < 3; ++i) {
    rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 10 + i}});
    ASSERT_TRUE(rad.waitText([&](const json& j) {
      return j.value("type", "") == "ack" && j.value("seq", -1) == 10 + i;
    }));
  }
  const std::string t = get(srv->port(), "/metrics").body;
  EXPECT_GE(sample(t, "lensroom_journal_records_total"), before + 3) << t;
  EXPECT_GT(sample(t, "lensroom_journal_bytes_total"), 100);
  srv.reset();
  journal.reset();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lensroom::test
