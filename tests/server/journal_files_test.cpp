// The journal directory's files: private modes (0700 directory, 0600 files, an open directory
// tightened), and links planted where the journal, a new segment or a snapshot's temporary file
// will be are never followed.
#include <sys/stat.h>
#include <unistd.h>

#include <sstream>

#include <gtest/gtest.h>

#include "server/durable.h"
#include "tests/server/journal_util.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;

unsigned modeOf(const fs::path& p) {
  struct stat st {};
  EXPECT_EQ(::lstat(p.c_str(), &st), 0) << p;
  return static_cast<unsigned>(st.st_mode & 07777);
}

server::ServerConfig configIn(const fs::path& dir) {
  server::ServerConfig c = journalConfig();
  c.journalDir = dir.string();
  return c;
}

TEST(JournalFiles, DirectoryAndFilesArePrivate) {
  const auto root = tempDir("jmodes");
  const fs::path dir = root / "j";
  std::ostringstream log;
  {
    auto d = server::DurableJournal::open(configIn(dir), journalScene(), ".", log);
    server::Session s = d->takeSession();
    d->writeSnapshot(s);
  }
  EXPECT_EQ(modeOf(dir), 0700u);
  EXPECT_EQ(modeOf(dir / server::kJournalFileName), 0600u);
  EXPECT_EQ(modeOf(dir / server::kSnapshotFileName), 0600u);
  // No temporary file is left behind.
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
  // A directory open to others is tightened, and the log says so.
  ASSERT_EQ(::chmod(dir.c_str(), 0755), 0);
  std::ostringstream log2;
  { auto d = server::DurableJournal::open(configIn(dir), journalScene(), ".", log2); }
  EXPECT_EQ(modeOf(dir), 0700u);
  EXPECT_NE(log2.str().find("was mode 0755"), std::string::npos) << log2.str();
  EXPECT_NE(log2.str().find("now 0700"), std::string::npos) << log2.str();
}

TEST(JournalFiles, PlantedLinksAreNotFollowed) {
  const auto root = tempDir("jlinks");
  const fs::path outside = root / "outside";
  writeBytes(outside, "precious");
  const fs::path dir = root / "j";
  fs::create_directories(dir);
  std::vector<server::SessionUser> users;
  for (const auto& u : journalConfig().users) users.push_back({u.id, u.name, u.role, u.token, ""});
  const auto header = server::journalHeaderJson(journalScene(), ".", users, journalConfig());

  // At the journal's name: creating and resuming refuse it.
  fs::create_symlink(outside, dir / "linked.lrj");
  EXPECT_THROW(server::JournalWriter::create(dir / "linked.lrj", 0, header), server::JournalError);
  EXPECT_THROW(server::JournalWriter::resume(dir / "linked.lrj", 16, 1), server::JournalError);
  fs::create_symlink(root / "absent", dir / "dangling.lrj");
  EXPECT_THROW(server::JournalWriter::create(dir / "dangling.lrj", 0, header),
               server::JournalError);
  EXPECT_FALSE(fs::exists(root / "absent"));

  // At a new segment's name: the rotation is refused, the journal goes on where it was.
  auto w = server::JournalWriter::create(dir / "real.lrj", 0, header);
  fs::create_symlink(outside, dir / "next.lrj");
  EXPECT_THROW(w.rotate(dir / "next.lrj", 0, header.dump(), "{}"), server::JournalError);
  EXPECT_EQ(w.path(), dir / "real.lrj");
  w.append(server::RecordKind::Input, 1, "rad", R"({"type":"sculpt","action":"save"})", true);
  w.sync();

  // At every temporary name a snapshot write could use (the old fixed one, and this process's).
  const fs::path snap = dir / "snapshot.json";
  fs::create_symlink(outside, snap.string() + ".tmp");
  for (int i = 0; i < 2000; ++i) {
    fs::create_symlink(
        outside, snap.string() + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(i));
  }
  for (int i = 0; i < 3; ++i) {
    try {
      server::writeFileAtomic(snap, "{\"overwritten\":true}");
    } catch (const server::JournalError&) {
      // Refusing to write is fine; writing through the link is not.
    }
  }
  EXPECT_EQ(readBytes(outside), "precious");
  EXPECT_TRUE(fs::is_symlink(dir / "linked.lrj"));
}

}  // namespace
}  // namespace lensroom::test
