// Group commit: a durable input's ack waits for the sync thread's report that its record is on
// disk, later acks and errors of the connection never overtake it, and the fdatasync happens off
// the session lock (another client is served while a sync is slow).
#include <atomic>
#include <chrono>
#include <mutex>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "server/durable.h"
#include "tests/server/journal_util.h"
#include "tests/server/ws_test_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

server::ServerConfig fastConfig() {
  server::ServerConfig c = testConfig();
  c.rateMessagesPerS = 1e6;
  c.rateBurst = 1e6;
  c.maxQueuedTextMessages = 1 << 16;
  c.renderer = "cpu";
  return c;
}

bool isAck(const nlohmann::json& j) {
  return j.value("type", "") == "ack";
}

// An observer with no disk: every durable input waits for record = its running number, and the
// test says when records are "synced".
struct FakeJournal {
  std::mutex m;
  server::SyncListener listener;
  std::uint64_t next = 1;
  server::InputObserver observer() {
    server::InputObserver o;
    o.accept = [this](const server::AcceptedInput& in) {
      server::InputDisposition d;
      if (server::isDurableInput(in.message->body)) d.waitForRecord = next++;
      return d;
    };
    o.listen = [this](server::SyncListener l) {
      std::lock_guard<std::mutex> lock(m);
      listener = std::move(l);
    };
    return o;
  }
  void report(std::uint64_t upTo, std::optional<std::string> error = std::nullopt) {
    std::lock_guard<std::mutex> lock(m);
    ASSERT_TRUE(listener);
    listener(server::SyncReport{upTo, std::move(error)});
  }
};

TEST(JournalGroupCommit, AnAckIsHeldUntilItsRecordIsSyncedAndNothingOvertakesIt) {
  FakeJournal fake;
  server::RenderServer srv(
      fastConfig(), server::builtinScene(16, 32),
      [] { return std::make_unique<ReferenceRenderer>(); }, fake.observer());
  srv.start();
  TestClient rad(srv.port());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 1}});        // durable: record 1
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 2}});    // not durable, after it
  rad.send({{"type", "sculpt"}, {"action", "undo_twice"}, {"seq", 3}});  // an error, after it
  // The state message (not an ack) may go before the held ack: the save is applied.
  const auto state = rad.waitText([](const nlohmann::json& j) {
    return j.value("type", "") == "state" && j["sculpt"]["count"] == 1;
  });
  ASSERT_TRUE(state);
  EXPECT_FALSE(rad.waitText(
      [](const nlohmann::json& j) { return isAck(j) || j.value("type", "") == "error"; },
      std::chrono::milliseconds(500)))
      << "an ack or error went before record 1 was synced";
  fake.report(1);
  std::vector<std::int64_t> order;
  for (int i = 0; i < 3; ++i) {
    const auto m = rad.waitText(
        [](const nlohmann::json& j) { return isAck(j) || j.value("type", "") == "error"; });
    ASSERT_TRUE(m);
    order.push_back((*m)["seq"].get<std::int64_t>());
  }
  EXPECT_EQ(order, (std::vector<std::int64_t>{1, 2, 3}));
  // A failed sync answers the held ack with `internal`, "applied but not durable".
  rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 4}});  // record 2
  ASSERT_TRUE(rad.waitText([](const nlohmann::json& j) {
    return j.value("type", "") == "state" && j["sculpt"]["count"] == 2;
  }));
  fake.report(1, "disk on fire");
  const auto err = rad.waitType("error");
  ASSERT_TRUE(err);
  EXPECT_EQ((*err)["seq"], 4);
  EXPECT_EQ((*err)["code"], "internal");
  EXPECT_NE((*err)["message"].get<std::string>().find("applied but not durable: disk on fire"),
            std::string::npos)
      << err->dump();
  srv.stop();
}

struct Durable {
  fs::path dir;
  std::unique_ptr<server::DurableJournal> journal;
  std::unique_ptr<server::RenderServer> srv;
  explicit Durable(const std::string& name, std::function<void()> hook = {}) {
    dir = tempDir(name);
    server::ServerConfig c = fastConfig();
    c.journalDir = (dir / "j").string();
    std::ostringstream log;
    journal = server::DurableJournal::open(c, server::builtinScene(16, 32), ".", log);
    if (hook) journal->writerForTest().setSyncHookForTest(std::move(hook));
    srv = std::make_unique<server::RenderServer>(
        c, journal->takeSession(), journal->resumeTimeUs(),
        [] { return std::make_unique<ReferenceRenderer>(); }, journal->observer());
    srv->start();
  }
  ~Durable() {
    srv->stop();
    srv.reset();
    journal.reset();
  }
};

TEST(JournalGroupCommit, ManyDurableInputsGetEveryAckInOrderFromFewerSyncs) {
  std::atomic<int> syncs{0};
  Durable d("jgroup", [&] {
    ++syncs;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a disk that takes its time
  });
  TestClient rad(d.srv->port());
  rad.hello("token-radiologist-0001");
  const int before = syncs.load();
  constexpr int kSaves = 300;
  for (int i = 0; i < kSaves; ++i) {
    rad.send(
        {{"type", "lens_pose"}, {"position", {0.01 * i, 0, 0}}, {"orientation", {1, 0, 0, 0}}});
    rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", i}});
  }
  std::vector<std::int64_t> acks;
  while (static_cast<int>(acks.size()) < kSaves) {
    const auto m = rad.waitText(
        [](const nlohmann::json& j) { return isAck(j) || j.value("type", "") == "error"; });
    ASSERT_TRUE(m) << acks.size() << " acks";
    ASSERT_TRUE(isAck(*m)) << m->dump();
    acks.push_back((*m)["seq"].get<std::int64_t>());
  }
  for (int i = 0; i < kSaves; ++i) ASSERT_EQ(acks[static_cast<std::size_t>(i)], i);
  const int used = syncs.load() - before;
  std::cout << kSaves << " durable saves acknowledged after " << used << " syncs" << std::endl;
  EXPECT_LT(used, kSaves / 2) << "every record was synced on its own";
  // Every acknowledged save is in the journal.
  EXPECT_EQ(d.srv->inspect([](const server::Session& s) { return s.scene().sculpt.saved.size(); }),
            static_cast<std::size_t>(kSaves));
}

TEST(JournalGroupCommit, ASlowSyncDoesNotStallOtherClients) {
  constexpr auto kSlow = std::chrono::milliseconds(1500);
  std::atomic<bool> slow{false};
  Durable d("jslow", [&] {
    if (slow.exchange(false)) std::this_thread::sleep_for(kSlow);
  });
  TestClient rad(d.srv->port());
  TestClient sur(d.srv->port());
  rad.hello("token-radiologist-0001");
  sur.hello("token-surgeon-00000001");
  slow = true;
  const auto t0 = Clock::now();
  rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 1}});
  // The surgeon sees the save's state and gets acks for inputs of his own while rad's sync sleeps.
  ASSERT_TRUE(sur.waitText([](const nlohmann::json& j) {
    return j.value("type", "") == "state" && j["sculpt"]["count"] == 1;
  }));
  sur.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 7}});
  ASSERT_TRUE(sur.waitText(isAck));
  const auto surDone = Clock::now() - t0;
  ASSERT_TRUE(rad.waitText(isAck));
  const auto radDone = Clock::now() - t0;
  EXPECT_LT(surDone, kSlow * 2 / 3) << "the other client waited for the sync";
  EXPECT_GE(radDone, kSlow) << "the ack went before its sync";
}

}  // namespace
}  // namespace lensroom::test
