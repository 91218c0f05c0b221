// Journal rotation and bounded recovery: after each snapshot the journal goes on in a new segment
// (header and checkpoint first), only journal_retain_segments segments are kept, a restart
// rebuilds the same session from what is kept, a replay of the directory still works, and
// recovery reads records one at a time (its memory does not grow with the journal).
#include <sys/resource.h>

#include <chrono>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "server/durable.h"
#include "server/replay.h"
#include "tests/server/journal_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;

// Plays inputs into a DurableJournal as the server does: applied to the session, then observed.
struct Driver {
  server::ServerConfig config = journalConfig();
  std::unique_ptr<server::DurableJournal> journal;
  std::optional<server::Session> session;
  TimeUs t = 0;
  Driver(const fs::path& dir, std::uint64_t every, int retain, std::ostream& log) {
    config.journalDir = dir.string();
    config.journalRetainSegments = retain;
    journal = server::DurableJournal::open(config, journalScene(), ".", log);
    journal->snapshotEvery = every;
    session.emplace(journal->takeSession());
    t = journal->resumeTimeUs();
  }
  void input(const std::string& user, const nlohmann::json& msg) {
    const auto parsed = protocol::parseClientMessage(msg.dump());
    ASSERT_TRUE(parsed.message) << msg.dump();
    t += 1000;
    ASSERT_TRUE(session->apply(user, parsed.message->body, t).ok()) << msg.dump();
    const auto d =
        journal->onAccepted(server::AcceptedInput{t, user, 1, &*parsed.message, &*session});
    ASSERT_FALSE(d.error) << d.error->message;
    // A user's pace, not a loop's: a checkpoint waits while the last snapshot is being written.
    if (paced) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  bool paced = true;
};

std::size_t segmentCount(const fs::path& dir) {
  return server::listSegments(dir).size();
}

TEST(JournalRotation, SegmentsStayBoundedAndARestartRecoversTheSameSession) {
  const auto root = tempDir("jrot");
  const fs::path dir = root / "j";
  std::ostringstream log;
  std::string state;
  std::size_t maxSegments = 0;
  {
    Driver d(dir, 10, 2, log);
    for (int i = 0; i < 300; ++i) {
      d.input("rad", pose(0.01 * i, 0, 0));
      if (i % 3 == 0) d.input("rad", {{"type", "sculpt"}, {"action", "save"}, {"seq", i}});
      if (i % 50 == 49) d.input("rad", {{"type", "sculpt"}, {"action", "undo"}, {"seq", i}});
      maxSegments = std::max(maxSegments, segmentCount(dir));
    }
    state = d.session->stateJson(d.t).dump();
    d.journal.reset();  // the sync thread finishes its last snapshot and prune
  }
  const auto segs = server::listSegments(dir);
  EXPECT_EQ(segs.size(), 2u);
  EXPECT_LE(maxSegments, 3u)
      << "retention did not keep up";  // the newest may exist before its prune
  EXPECT_FALSE(fs::exists(dir / server::kJournalFileName)) << "the first segment was kept";
  for (const auto& [base, path] : segs) {
    const auto j = server::readJournal(path);
    EXPECT_EQ(j.base, base);
    EXPECT_FALSE(j.tailError) << *j.tailError;
    ASSERT_GE(j.records.size(), 2u);
    EXPECT_EQ(j.records[0].kind, server::RecordKind::Header);
    EXPECT_EQ(j.records[1].kind, server::RecordKind::Checkpoint);
    EXPECT_LE(j.records.size(),
              60u);  // about 10 inputs between snapshots, plus header and checkpoint
  }
  EXPECT_GT(segs.back().first, 300u) << "few rotations";
  // A restart rebuilds the same session from the retained segments and snapshot.
  std::ostringstream log2;
  {
    Driver again(dir, 10, 2, log2);
    EXPECT_EQ(again.session->stateJson(again.t).dump(), state) << log2.str();
    EXPECT_NE(log2.str().find("segments from record"), std::string::npos) << log2.str();
  }
  // Without the snapshot, from the newest checkpoint.
  fs::remove(dir / server::kSnapshotFileName);
  std::ostringstream log3;
  {
    Driver again(dir, 1000, 2, log3);
    EXPECT_EQ(again.session->stateJson(again.t).dump(), state) << log3.str();
    EXPECT_NE(log3.str().find("checkpoint after record"), std::string::npos) << log3.str();
  }
  // A replay of the directory starts from the first retained checkpoint and ends in that state.
  server::ReplayOptions o;
  o.everyRecord = false;
  const auto r = server::replayJournal(dir, o);
  EXPECT_FALSE(r.tailError) << *r.tailError;
  EXPECT_EQ(r.session->stateJson(r.endUs)["sculpt"], nlohmann::json::parse(state)["sculpt"]);
  // So does a replay of the newest segment alone.
  const auto last = server::replayJournal(server::listSegments(dir).back().second, o);
  EXPECT_EQ(last.session->stateJson(last.endUs)["sculpt"], nlohmann::json::parse(state)["sculpt"]);
}

TEST(JournalRotation, RetainingMoreSegmentsKeepsMore) {
  const auto root = tempDir("jrot5");
  const fs::path dir = root / "j";
  std::ostringstream log;
  {
    Driver d(dir, 5, 5, log);
    for (int i = 0; i < 100; ++i)
      d.input("rad", {{"type", "sculpt"}, {"action", "save"}, {"seq", i}});
  }
  EXPECT_EQ(segmentCount(dir), 5u);
}

long maxRssKb() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

TEST(JournalRotation, RecoveryStreamsTheJournal) {
  const auto root = tempDir("jstream");
  const fs::path dir = root / "j";
  std::ostringstream log;
  {
    Driver d(dir, 1'000'000'000, 2, log);  // no snapshot: one long segment
    d.paced = false;
    // Records as large as a slice scroll gets, many of them.
    for (int i = 0; i < 150'000; ++i) {
      d.input(i % 2 ? "rad" : "sur",
              {{"type", "slice_scroll"}, {"depth", 0.25 + 0.5 * (i % 1000) / 1000.0}});
    }
  }
  const auto bytes = fs::file_size(dir / server::kJournalFileName);
  ASSERT_GT(bytes, 8u << 20);
  const long before = maxRssKb();
  std::ostringstream log2;
  Driver again(dir, 1'000'000'000, 2, log2);
  const long grown = maxRssKb() - before;
  std::cout << "journal " << (bytes >> 10) << " KiB; recovery grew the peak RSS by " << grown
            << " KiB" << std::endl;
  EXPECT_NE(log2.str().find("150000 records applied"), std::string::npos) << log2.str();
  // Holding the file (and its records) would grow the peak by more than the file's size.
  EXPECT_LT(grown * 1024, static_cast<long>(bytes / 2));
}

}  // namespace
}  // namespace lensroom::test
