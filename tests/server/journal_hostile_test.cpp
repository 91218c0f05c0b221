// A hostile journal or snapshot: every value read back is checked like a client message. User ids
// that are not protocol::isValidUserId, JSON nested past the parse limit, undo stacks that do not
// fit the saved poses, and solids out of range are refused with what was wrong, never a crash;
// lensroom-replay never writes outside its --out directory.
#include <sys/wait.h>

#include <cstdlib>
#include <sstream>

#include <gtest/gtest.h>

#include "protocol/messages.h"
#include "server/durable.h"
#include "server/replay.h"
#include "tests/server/journal_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using server::JournalError;

std::vector<server::SessionUser> configUsers() {
  std::vector<server::SessionUser> users;
  for (const auto& u : journalConfig().users) users.push_back({u.id, u.name, u.role, u.token, ""});
  return users;
}

fs::path journalWithHeader(const fs::path& p, const nlohmann::json& header) {
  fs::remove(p);
  auto w = server::JournalWriter::create(p, 0, header);
  return p;
}

std::string deepArray(int depth) {
  return std::string(static_cast<std::size_t>(depth), '[') +
         std::string(static_cast<std::size_t>(depth), ']');
}

template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(JournalHostile, AHeaderUserIdThatIsNoUserIdIsRefused) {
  const auto dir = tempDir("jbadid");
  auto users = configUsers();
  users[0].id = "../x";
  const auto p = journalWithHeader(
      dir / "bad.lrj", server::journalHeaderJson(journalScene(), ".", users, journalConfig()));
  const std::string e = errorOf([&] { server::replayJournal(p); });
  EXPECT_NE(e.find("record 0: user id \"../x\" is not " + std::string(protocol::kUserIdRule)),
            std::string::npos)
      << e;
}

fs::path replayBinary() {
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin/lensroom-replay";
}

TEST(JournalHostile, ReplayNeverWritesOutsideItsOutDirectory) {
  ASSERT_TRUE(fs::exists(replayBinary())) << replayBinary();
  const auto dir = tempDir("jescape");
  fs::create_directories(dir / "a" / "out");
  auto users = configUsers();
  users[0].id = "../x";  // a view named so would be written as out/../x-00000.png
  const auto p = journalWithHeader(
      dir / "bad.lrj", server::journalHeaderJson(journalScene(), ".", users, journalConfig()));
  const std::string cmd = replayBinary().string() + " " + p.string() + " --out " +
                          (dir / "a" / "out").string() + " > " + (dir / "log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  const std::string log = readBytes(dir / "log");
  EXPECT_NE(log.find("user id \"../x\" is not"), std::string::npos) << log;
  // Nothing beside out/, nothing in it.
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir / "a"))
    names.push_back(e.path().filename().string());
  EXPECT_EQ(names, std::vector<std::string>{"out"});
  EXPECT_TRUE(fs::is_empty(dir / "a" / "out"));
}

TEST(JournalHostile, DeeplyNestedHeaderOrSnapshotIsRefusedWithoutACrash) {
  const auto dir = tempDir("jdeep");
  // A valid frame around a header whose scene nests a million arrays: copying or dumping it
  // would recurse a million times.
  auto header = server::journalHeaderJson(journalScene(), ".", configUsers(), journalConfig());
  std::string text = header.dump();
  const std::string sceneJson = header.at("scene").dump();
  const auto at = text.find(sceneJson);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, sceneJson.size(), deepArray(1'000'000));
  const fs::path p = dir / "deep.lrj";
  {
    std::vector<std::uint8_t> bytes(server::kJournalMagic, server::kJournalMagic + 8);
    for (std::uint32_t v : {1u, 0u}) {
      for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
    }
    const auto rec =
        server::encodeRecord({0, 0, server::RecordKind::Header, server::kRecordDurable, "", text});
    bytes.insert(bytes.end(), rec.begin(), rec.end());
    writeBytes(p, std::string(bytes.begin(), bytes.end()));
  }
  const std::string e = errorOf([&] { server::replayJournal(p); });
  EXPECT_NE(e.find("record 0"), std::string::npos) << e.substr(0, 300);
  EXPECT_NE(e.find("nested deeper than 64"), std::string::npos) << e.substr(0, 300);
  EXPECT_THROW(server::parseJournalJson(deepArray(65)), JournalError);
  EXPECT_NO_THROW(server::parseJournalJson(deepArray(64)));

  // The same in a snapshot: recovery reports it unusable and rebuilds from the journal.
  server::ServerConfig c = journalConfig();
  c.journalDir = (dir / "j").string();
  std::ostringstream log;
  { auto d = server::DurableJournal::open(c, journalScene(), ".", log); }
  writeBytes(
      dir / "j" / server::kSnapshotFileName,
      "{\"format\":\"lensroom-snapshot\",\"version\":1,\"record\":0,\"time_us\":0,\"session\":" +
          deepArray(1'000'000) + "}");
  std::ostringstream log2;
  { auto d = server::DurableJournal::open(c, journalScene(), ".", log2); }
  EXPECT_NE(log2.str().find("snapshot.json unreadable"), std::string::npos)
      << log2.str().substr(0, 300);
  EXPECT_NE(log2.str().find("nested deeper than 64"), std::string::npos)
      << log2.str().substr(0, 300);
}

// A session with two saved poses and its snapshot, to edit.
struct Saved {
  server::Session session = server::sessionForConfig(journalConfig(), journalScene());
  nlohmann::json doc;
  Saved() {
    for (int i = 0; i < 2; ++i) {
      const auto pose = protocol::parseClientMessage(nlohmann::json{
          {"type", "lens_pose"},
          {"position", {i, 0, 0}},
          {"orientation", {1, 0, 0, 0}}}.dump());
      EXPECT_TRUE(session.apply("rad", pose.message->body, 10 + i).ok());
      const auto save = protocol::parseClientMessage(R"({"type":"sculpt","action":"save"})");
      EXPECT_TRUE(session.apply("rad", save.message->body, 20 + i).ok());
    }
    doc = session.checkpointJson();
  }
  std::string restore(const nlohmann::json& d) {
    server::Session s = server::sessionForConfig(journalConfig(), journalScene());
    const std::string before = s.checkpointJson().dump();
    const std::string e = errorOf([&] { s.restoreCheckpoint(d, "."); });
    if (e != "(no error)") {
      EXPECT_EQ(s.checkpointJson().dump(), before) << "a refused snapshot changed the session";
      return e;
    }
    // Accepted: undo everything it claims, which must not crash.
    const auto undo = protocol::parseClientMessage(R"({"type":"sculpt","action":"undo"})");
    for (int i = 0; i < 8; ++i) s.apply("rad", undo.message->body, 100);
    return e;
  }
};

TEST(JournalHostile, SnapshotUndoStacksMustFitTheSavedPoses) {
  Saved s;
  EXPECT_EQ(s.restore(s.doc), "(no error)");
  auto d = s.doc;
  d["sculpt_saved"] = nlohmann::json::array();  // two save ops to undo, no pose saved
  std::string e = s.restore(d);
  EXPECT_NE(e.find("/undo/1: a save to undo, but no saved pose is left"), std::string::npos) << e;
  d = s.doc;
  d["undo"][0]["solids"] = nlohmann::json::array();  // a save of no solid
  e = s.restore(d);
  EXPECT_NE(e.find("/undo/0: a save op holds 0 solids"), std::string::npos) << e;
  d = s.doc;
  d["undo"].push_back(
      {{"kind", "clear"}, {"solids", s.doc["sculpt_saved"]}});  // a clear, then 2 saved
  e = s.restore(d);
  EXPECT_NE(e.find("/undo/2: a clear to undo, but 2 poses were saved after it"), std::string::npos)
      << e;
  d = s.doc;
  d["redo"].push_back({{"kind", "clear"}, {"solids", {s.doc["sculpt_saved"][0]}}});
  e = s.restore(d);
  EXPECT_NE(e.find("/redo/0: a clear of 1 poses to redo over 2"), std::string::npos) << e;
  d = s.doc;
  d["undo"] = nlohmann::json::object();
  e = s.restore(d);
  EXPECT_NE(e.find("/undo: not an array"), std::string::npos) << e;
}

TEST(JournalHostile, SnapshotSolidsAreRangeCheckedAndCounted) {
  Saved s;
  const nlohmann::json good = s.doc["sculpt_saved"][0];
  auto with = [&](const std::string& member, const nlohmann::json& value) {
    auto d = s.doc;
    d["sculpt_saved"][1][member] = value;
    return s.restore(d);
  };
  EXPECT_NE(with("shape", "dodecahedron").find("/sculpt_saved/1/shape: unknown solid shape"),
            std::string::npos);
  EXPECT_NE(with("position", {0, 2e5, 0}).find("/sculpt_saved/1/position/1: beyond 1e5 mm"),
            std::string::npos);
  EXPECT_NE(with("position", {0, 0}).find("/sculpt_saved/1/position: wrong length"),
            std::string::npos);
  EXPECT_NE(with("position", {0, "x", 0}).find("/sculpt_saved/1/position/1: not a number"),
            std::string::npos);
  EXPECT_NE(
      with("orientation", {2, 0, 0, 0}).find("/sculpt_saved/1/orientation: not a unit quaternion"),
      std::string::npos);
  EXPECT_NE(with("size", {1, 0, 1}).find("/sculpt_saved/1/size/1: not in (0, 1e4] mm"),
            std::string::npos);
  EXPECT_NE(with("size", {1, 2e4, 1}).find("/sculpt_saved/1/size/1: not in (0, 1e4] mm"),
            std::string::npos);
  EXPECT_NE(with("size", {-1, 1, 1}).find("/sculpt_saved/1/size/0"), std::string::npos);
  // An orientation off unit by less than the tolerance is a rounding, not an attack.
  EXPECT_EQ(with("orientation", {1.0005, 0, 0, 0}), "(no error)");
  // More solids than a session keeps.
  auto d = s.doc;
  d["undo"] = nlohmann::json::array();
  d["sculpt_saved"] = nlohmann::json::array();
  for (std::size_t i = 0; i <= server::kMaxSculptPoses; ++i) d["sculpt_saved"].push_back(good);
  const std::string e = s.restore(d);
  EXPECT_NE(e.find("/sculpt_saved: " + std::to_string(server::kMaxSculptPoses + 1) +
                   " solids, more than"),
            std::string::npos)
      << e;
  // A controller that is no user of the session, quoted like a client's string.
  d = s.doc;
  d["control"]["sur"]["controller"] = std::string(300, 'z');
  const std::string c = s.restore(d);
  EXPECT_NE(c.find("/control/sur/controller: unknown user \"zzz"), std::string::npos) << c;
  EXPECT_LT(c.size(), 200u) << "the id is quoted in full";
}

}  // namespace
}  // namespace lensroom::test
