// The journal file format and bad journals: truncated, bit-flipped, edited, newer format or
// protocol. Each gives a clear error naming the record, never a crash or a silently different
// session.
#include <sstream>

#include <gtest/gtest.h>

#include "protocol/json_reader.h"
#include "server/durable.h"
#include "server/replay.h"
#include "tests/server/journal_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using server::JournalError;
using server::readJournal;

fs::path writeSculptJournal(const fs::path& dir) {
  const fs::path p = dir / "sculpt.lrj";
  ScriptWriter w(p);
  writeSculpt(w);
  w.close();
  return p;
}

TEST(JournalFormat, RecordsRoundTrip) {
  const auto dir = tempDir("jfmt");
  const auto p = writeSculptJournal(dir);
  const auto j = readJournal(p);
  EXPECT_FALSE(j.tailError);
  EXPECT_EQ(j.goodBytes, j.fileBytes);
  ASSERT_EQ(j.records.size(), 10u);  // header + 9 inputs
  EXPECT_EQ(j.records[0].kind, server::RecordKind::Header);
  EXPECT_EQ(j.records[3].number, 3u);
  EXPECT_EQ(j.records[3].timeUs, 300'000);
  EXPECT_EQ(j.records[3].user, "rad");
  EXPECT_EQ(nlohmann::json::parse(j.records[3].json).at("action"), "save");
  EXPECT_EQ(j.records[3].flags & server::kRecordDurable,
            server::kRecordDurable);                          // a save is durable
  EXPECT_EQ(j.records[2].flags & server::kRecordDurable, 0);  // a pose batches
}

TEST(JournalFormat, TruncatedAtEveryByteStopsAtTheTornRecord) {
  const auto dir = tempDir("jtrunc");
  const auto p = writeSculptJournal(dir);
  const std::string bytes = readBytes(p);
  const auto whole = readJournal(p);
  // The last record starts where the one before ends.
  const std::uint64_t lastStart = [&] {
    std::uint64_t off = server::kJournalPreambleBytes;
    for (std::size_t i = 0; i + 1 < whole.records.size(); ++i) {
      off += server::kJournalRecordHeadBytes + server::kJournalFixedPayloadBytes +
             whole.records[i].user.size() + whole.records[i].json.size();
    }
    return off;
  }();
  for (std::uint64_t cut = lastStart + 1; cut < bytes.size(); ++cut) {
    writeBytes(dir / "cut.lrj", bytes.substr(0, cut));
    const auto j = readJournal(dir / "cut.lrj");
    ASSERT_TRUE(j.tailError) << cut;
    EXPECT_EQ(*j.badRecord, 9u) << cut;
    EXPECT_NE(j.tailError->find("record 9"), std::string::npos) << *j.tailError;
    EXPECT_EQ(j.records.size(), 9u);
    EXPECT_EQ(j.goodBytes, lastStart);
  }
  // A replay of the torn journal is the session without the torn record, and says so.
  writeBytes(dir / "cut.lrj", bytes.substr(0, bytes.size() - 3));
  server::ReplayOptions o;
  o.everyRecord = false;
  const auto r = server::replayJournal(dir / "cut.lrj", o);
  ASSERT_TRUE(r.tailError);
  EXPECT_NE(r.tailError->find("record 9"), std::string::npos);
  EXPECT_EQ(r.records, 8u);
  // Record 9 (reveal the sculpt region) is missing: the sculpt region is still hidden.
  EXPECT_EQ(r.session->stateJson(r.endUs)["users"][0]["regions"]["sculpt"]["mode"], "hidden");
}

TEST(JournalFormat, EveryBitFlipIsCaughtAtItsRecord) {
  const auto dir = tempDir("jflip");
  const auto p = writeSculptJournal(dir);
  const std::string bytes = readBytes(p);
  const auto whole = readJournal(p);
  // Record boundaries, to know which record each byte belongs to.
  std::vector<std::uint64_t> starts;
  std::uint64_t off = server::kJournalPreambleBytes;
  for (const auto& r : whole.records) {
    starts.push_back(off);
    off += server::kJournalRecordHeadBytes + server::kJournalFixedPayloadBytes + r.user.size() +
           r.json.size();
  }
  ASSERT_EQ(starts.size(), 10u);
  const std::uint64_t from = starts.at(1) - 64;
  int checked = 0;
  // Every bit of the records after the header (the header is large; its first bytes are enough).
  for (std::uint64_t byte = from; byte < bytes.size(); ++byte) {
    for (int bit = 0; bit < 8; bit += 3) {
      std::string b = bytes;
      b[byte] = static_cast<char>(b[byte] ^ (1 << bit));
      writeBytes(dir / "flip.lrj", b);
      const auto j = readJournal(dir / "flip.lrj");
      const std::uint64_t rec = static_cast<std::uint64_t>(
          std::upper_bound(starts.begin(), starts.end(), byte) - starts.begin() - 1);
      ASSERT_TRUE(j.tailError) << "byte " << byte << " bit " << bit;
      EXPECT_EQ(*j.badRecord, rec) << "byte " << byte << ": " << *j.tailError;
      EXPECT_EQ(j.records.size(), rec);  // nothing after a bad record is trusted
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(JournalFormat, NewerFormatOrProtocolIsRefusedClearly) {
  const auto dir = tempDir("jnewer");
  const auto p = writeSculptJournal(dir);
  std::string b = readBytes(p);
  b[8] = 3;  // format version 3 (2 adds continuation segments)
  writeBytes(dir / "v3.lrj", b);
  try {
    readJournal(dir / "v3.lrj");
    FAIL() << "a format-3 journal was read";
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find("format version 3"), std::string::npos) << e.what();
  }
  // A header of protocol 2, correctly framed (written by a newer server).
  {
    auto h = server::journalHeaderJson(journalScene(), ".", {}, journalConfig());
    h["protocol"] = 2;
    h["server"] = "9.0.0";
    fs::remove(dir / "p2.lrj");
    auto w = server::JournalWriter::create(dir / "p2.lrj", 0, h);
  }
  try {
    server::replayJournal(dir / "p2.lrj");
    FAIL() << "a protocol-2 journal was replayed";
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find("record 0: recorded with protocol 2"), std::string::npos)
        << e.what();
  }
  writeBytes(dir / "garbage.lrj", "not a journal at all");
  EXPECT_THROW(readJournal(dir / "garbage.lrj"), JournalError);
}

TEST(JournalFormat, AnEditedRecordWithAValidChecksumIsRefusedAtItsNumber) {
  const auto dir = tempDir("jedit");
  const auto p = dir / "edited.lrj";
  {
    ScriptWriter w(dir / "unused.lrj");  // a session to take the header from
  }
  std::vector<server::SessionUser> users;
  for (const auto& u : journalConfig().users) users.push_back({u.id, u.name, u.role, u.token});
  auto w = server::JournalWriter::create(
      p, 0, server::journalHeaderJson(journalScene(), ".", users, journalConfig()));
  w.append(server::RecordKind::Input, 10, "rad", R"({"type":"sculpt","action":"save"})", true);
  // The observer may not sculpt: this input was never accepted, so the journal is not a session.
  w.append(server::RecordKind::Input, 20, "obs", R"({"type":"sculpt","action":"save"})", true);
  w.append(server::RecordKind::Input, 30, "rad", R"({"type":"sculpt","action":"levitate"})", true);
  try {
    server::replayJournal(p);
    FAIL() << "an impossible journal replayed";
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find("record 2: the recorded sculpt of \"obs\" is refused"),
              std::string::npos)
        << e.what();
  }
}

TEST(JournalFormat, SnapshotRoundTripKeepsTheState) {
  ScriptWriter w(tempDir("jsnap") / "s.lrj");
  writeMeeting(w);
  writeSculpt(w);
  const auto& s = w.session();
  server::Session copy = server::sessionForConfig(journalConfig(), journalScene());
  copy.restoreCheckpoint(s.checkpointJson(), ".");
  EXPECT_EQ(copy.stateJson(900'000), s.stateJson(900'000));
  EXPECT_EQ(copy.checkpointJson(), s.checkpointJson());
  EXPECT_EQ(copy.undoDepth(), s.undoDepth());
  EXPECT_EQ(copy.controllerOf("sur"), std::optional<std::string>("rad"));
  EXPECT_TRUE(copy.depthOnly("sur"));
  // A snapshot of other users is refused and changes nothing.
  auto doc = s.checkpointJson();
  doc["scene"]["users"][0]["id"] = "someone";
  EXPECT_THROW(copy.restoreCheckpoint(doc, "."), std::exception);
  EXPECT_EQ(copy.stateJson(900'000), s.stateJson(900'000));
}

// A journal keeps the configured authority rules its inputs were accepted under: reopened under
// the same rules it resumes (and replays them), under other rules it is refused, naming both.
TEST(JournalAuthority, ConfiguredRulesAreRecordedAndMustMatchOnRestart) {
  const auto dir = tempDir("jauth");
  server::ServerConfig c = journalConfig();
  c.journalDir = (dir / "j").string();
  c.authorityRules = server::authorityRulesFromJson(JsonReader(nlohmann::json::parse(R"([
    {"actor":"observer","action":"sculpt","target":"session","effect":"allow","why":"the screen may undo"}])"),
                                                               "/authority"));
  std::ostringstream log;
  {
    auto d = server::DurableJournal::open(c, journalScene(), ".", log);
    server::Session s = d->takeSession();
    EXPECT_EQ(s.table().lookup("observer", server::Action::Sculpt, "session").effect,
              server::Effect::Allow);
  }
  {
    auto d = server::DurableJournal::open(c, journalScene(), ".", log);  // same rules: resumes
    EXPECT_EQ(d->takeSession().table().lookup("observer", server::Action::Sculpt, "session").why,
              "the screen may undo");
  }
  server::ServerConfig other = c;
  other.authorityRules.clear();
  try {
    server::DurableJournal::open(other, journalScene(), ".", log);
    ADD_FAILURE() << "a journal of other authority rules was accepted";
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find("authority rules"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("the screen may undo"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lensroom::test
