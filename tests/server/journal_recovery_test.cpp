// Durable sessions: the real lensroom-serve binary is killed with SIGKILL in the middle of a burst
// of sculpt saves, restarted on the same journal directory, and every acknowledged save is there.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <set>

#include <gtest/gtest.h>

#include "renderer/core/scene_file.h"
#include "server/replay.h"
#include "testkit/server_process.h"
#include "tests/server/journal_util.h"
#include "tests/server/ws_test_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;

fs::path serveBinary() {
  // Test executables live in <build>/tests, tools in <build>/bin.
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin/lensroom-serve";
}

// lensroom-serve on `config`, its output in server.log beside it.
struct ServeProcess : ServerProcess {
  explicit ServeProcess(const fs::path& config)
      : ServerProcess(serveBinary(), {"--config", config.string()},
                      config.parent_path() / "server.log") {}
};

fs::path writeConfig(const fs::path& dir) {
  saveSceneFile(dir / "scene.json", journalScene());
  nlohmann::json users = nlohmann::json::array();
  for (const auto& u : journalConfig().users) {
    users.push_back({{"id", u.id}, {"name", u.name}, {"role", u.role}, {"token", u.token}});
  }
  const nlohmann::json cfg = {
      {"listen", {{"address", "127.0.0.1"}, {"port", 0}}},
      {"users", users},
      {"scene", (dir / "scene.json").string()},
      {"renderer", "cpu"},
      {"limits",
       {{"rate_messages_per_s", 1e6}, {"rate_burst", 1e6}, {"max_queued_text_messages", 1 << 16}}},
      {"frames", {{"render_threads", 1}}},
      {"journal_dir", (dir / "journal").string()}};
  std::ofstream(dir / "config.json") << cfg.dump(1);
  return dir / "config.json";
}

TEST(JournalRecovery, EveryAcknowledgedSaveSurvivesSigkill) {
  ASSERT_TRUE(fs::exists(serveBinary())) << serveBinary();
  const auto dir = tempDir("jkill");
  const auto config = writeConfig(dir);
  constexpr int kSaves = 400;
  std::set<std::int64_t> acked;
  {
    ServeProcess serve(config);
    ASSERT_GT(serve.port(), 0) << serve.output();
    TestClient rad(serve.port());
    ASSERT_TRUE(rad.ok());
    rad.hello("token-radiologist-0001");
    // The burst: a pose then a save, each save at its own x, so every save is identifiable. Acks
    // are collected while sending, and the server is killed as soon as kSaves / 4 are in: the
    // saves sent after them are still in flight (in the socket or being applied).
    auto collect = [&] {
      for (const auto& t : rad.texts) {
        if (t.value("type", "") == "ack") acked.insert(t["seq"].get<std::int64_t>());
      }
    };
    // At most kWindow saves are unacknowledged at any time, so the kill lands inside the burst.
    constexpr int kWindow = 32;
    int sent = 0;
    while (sent < kSaves && acked.size() < kSaves / 4) {
      while (sent < kSaves && sent - static_cast<int>(acked.size()) < kWindow) {
        rad.send(pose(0.01 * sent, 0, 0));
        rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", sent}});
        ++sent;
      }
      rad.pump(std::chrono::milliseconds(100));
      collect();
    }
    while (acked.size() < kSaves / 4 && rad.pump(std::chrono::milliseconds(5000))) collect();
    ASSERT_GE(acked.size(), static_cast<std::size_t>(kSaves / 4));
    serve.kill9();
    std::cout << "sent " << sent << " saves, " << acked.size() << " acknowledged at SIGKILL"
              << std::endl;
    // Acks already on the wire before the kill count too: read what is left.
    while (rad.pump(std::chrono::milliseconds(500))) collect();
    collect();
  }
  ASSERT_FALSE(acked.empty());
  const std::int64_t lastAcked = *acked.rbegin();

  ServeProcess again(config);
  ASSERT_GT(again.port(), 0) << again.output();
  EXPECT_NE(again.output().find("journal: "), std::string::npos) << again.output();
  TestClient rad(again.port());
  const auto welcome = rad.hello("token-radiologist-0001");
  const auto count = welcome["state"]["sculpt"]["count"].get<std::int64_t>();
  EXPECT_GE(count, lastAcked + 1) << again.output();  // saves are applied in order: a prefix
  EXPECT_LT(count, kSaves);  // the burst was cut: the kill landed inside it
  // What the kill caught (informational: how far the burst got depends on the machine).
  std::cout << "acknowledged " << acked.size() << " of " << kSaves << " saves before SIGKILL; "
            << count << " recovered" << std::endl;
  // The server goes on: one more save is acknowledged and journalled after the restart.
  rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 10'000}});
  ASSERT_TRUE(rad.waitText([](const nlohmann::json& j) { return j.value("type", "") == "ack"; }));
  again.stop(std::chrono::seconds(60));

  // The journal (with its restore marker) replays to the same saves, each at its own pose.
  const auto r = server::replayJournal(dir / "journal" / server::kJournalFileName, [] {
    server::ReplayOptions o;
    o.everyRecord = false;
    return o;
  }());
  EXPECT_FALSE(r.tailError);
  const auto& saved = r.session->scene().sculpt.saved;
  ASSERT_EQ(static_cast<std::int64_t>(saved.size()), count + 1);
  for (std::int64_t i = 0; i < count; ++i) {
    EXPECT_DOUBLE_EQ(saved[static_cast<std::size_t>(i)].pose.position.x,
                     0.01 * static_cast<double>(i))
        << i;
  }
  // The clean stop left a snapshot after the last record; a third start uses it.
  ASSERT_TRUE(fs::exists(dir / "journal" / server::kSnapshotFileName));
  ServeProcess third(config);
  ASSERT_GT(third.port(), 0) << third.output();
  EXPECT_NE(third.output().find("snapshot after record"), std::string::npos) << third.output();
  TestClient rad3(third.port());
  EXPECT_EQ(rad3.hello("token-radiologist-0001")["state"]["sculpt"]["count"].get<std::int64_t>(),
            count + 1);
}

// A service manager stops the server with SIGTERM (systemd, Kubernetes) or SIGHUP (a closed
// terminal): each is a clean stop, exit status 0, with the journal's snapshot written.
TEST(JournalRecovery, SigtermAndSighupStopCleanlyWithASnapshot) {
  ASSERT_TRUE(fs::exists(serveBinary())) << serveBinary();
  for (const int sig : {SIGTERM, SIGHUP}) {
    const auto dir = tempDir("jsignal-" + std::to_string(sig));
    const auto config = writeConfig(dir);
    ServeProcess srv(config);
    ASSERT_GT(srv.port(), 0) << srv.output();
    {
      TestClient rad(srv.port());
      rad.hello("token-radiologist-0001");
      rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 1}});
      ASSERT_TRUE(
          rad.waitText([](const nlohmann::json& j) { return j.value("type", "") == "ack"; }));
    }
    const int status = srv.stop(std::chrono::seconds(60), sig);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << "signal " << sig << ": " << status;
    EXPECT_NE(srv.output().find("stopping (signal " + std::to_string(sig) + ")"), std::string::npos)
        << srv.output();
    EXPECT_TRUE(fs::exists(dir / "journal" / server::kSnapshotFileName)) << "signal " << sig;
    ServeProcess again(config);
    ASSERT_GT(again.port(), 0) << again.output();
    EXPECT_NE(again.output().find("snapshot after record"), std::string::npos) << again.output();
  }
}

TEST(JournalRecovery, ATornTailIsCutAndReported) {
  const auto dir = tempDir("jtorn");
  const auto config = writeConfig(dir);
  {
    ServeProcess serve(config);
    ASSERT_GT(serve.port(), 0) << serve.output();
    TestClient rad(serve.port());
    rad.hello("token-radiologist-0001");
    for (int i = 0; i < 3; ++i) {
      rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", i}});
      ASSERT_TRUE(rad.waitType("ack"));
    }
    serve.kill9();
  }
  // Half a record at the end, as a crash in the middle of a write leaves it.
  const fs::path j = dir / "journal" / server::kJournalFileName;
  const std::string bytes = readBytes(j);
  const auto records = server::readJournal(j).records.size();
  writeBytes(j, bytes + bytes.substr(bytes.size() - 30, 20));
  ServeProcess serve(config);
  ASSERT_GT(serve.port(), 0) << serve.output();
  EXPECT_NE(serve.output().find("the tail is cut at record " + std::to_string(records)),
            std::string::npos)
      << serve.output();
  EXPECT_TRUE(fs::exists(dir / "journal" / ("journal.lrj.cut-" + std::to_string(records))));
  TestClient rad(serve.port());
  EXPECT_EQ(rad.hello("token-radiologist-0001")["state"]["sculpt"]["count"], 3);
}

}  // namespace
}  // namespace lensroom::test
