#pragma once
// Durable sessions (issue 8): the server's journal directory, recovery on start, and the one
// interpretation of journal records that recovery and replay share.
//
// A journal directory holds `journal.lrj` (server/journal.h) and `snapshot.json` (the session
// after some record, written atomically). On start:
//  * no journal: a new session; the journal is created with a header record holding the scene,
//    the users (ids, names, roles; never tokens) and the render settings.
//  * a journal: the session is rebuilt from its header, or from the snapshot when there is one,
//    plus every readable record after it. A torn or corrupt tail is reported with its record
//    number, kept aside (`journal.lrj.cut-N`) and cut off, so appends continue after the last
//    good record. A restore marker is appended. The session clock resumes at the last record's
//    time (downtime does not pass on the session clock).
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/config.h"
#include "server/journal.h"
#include "server/server.h"
#include "server/session.h"

namespace lensroom::server {

inline constexpr const char* kJournalFileName = "journal.lrj";
inline constexpr const char* kSnapshotFileName = "snapshot.json";

// The session header (record 0).
struct JournalHeader {
  int protocol = 0;
  std::string server;
  nlohmann::json scene;                 // a scene document
  std::filesystem::path sceneDir;       // resolves its relative dataset paths
  std::vector<SessionUser> users;       // tokens empty
  nlohmann::json render;                // step, jpeg_quality, jpeg_subsample, renderer
  std::vector<Rule> authority;          // the config's authority rules (over the defaults)
};
nlohmann::json journalHeaderJson(const Scene& scene, const std::filesystem::path& sceneDir,
                                 const std::vector<SessionUser>& users, const ServerConfig& config);
// Throws JournalError "record 0: ..." (newer protocol, missing members).
JournalHeader parseJournalHeader(const JournalRecord& r);

// Records are durable (fsync'ed before the acknowledgement) when they are acknowledged and change
// session state: every input but the continuous ones (poses, nudges, camera, scrolls) and
// subscribe (which changes only what a connection receives).
bool isDurableInput(const protocol::Body& b);

// Applies journal records to a session in order. Inputs are parsed again (protocol validation)
// and applied at their session time; an input that fails validation, or that the session refuses
// (it was accepted when recorded), is an error: JournalError "record N: ...", and the session is
// left as it was after record N-1. Restore markers make the round trip through a snapshot at the
// record the restarted server's snapshot was taken after (`roundTrips`, from scanRestores()).
class JournalApplier {
 public:
  JournalApplier(Session& s, std::filesystem::path sceneDir, std::set<std::uint64_t> roundTrips)
      : session_(s), sceneDir_(std::move(sceneDir)), roundTrips_(std::move(roundTrips)) {}
  // Returns the views the record may have changed (a restore marker: every view).
  std::vector<ViewId> apply(const JournalRecord& r);
 private:
  Session& session_;
  std::filesystem::path sceneDir_;
  std::set<std::uint64_t> roundTrips_;
};
// The snapshot records that restore markers name.
std::set<std::uint64_t> scanRestores(const std::vector<JournalRecord>& records);

// The session a header describes, users given (recovery: the config's, with tokens) or taken from
// the header with placeholder tokens (replay).
Session sessionFromHeader(const JournalHeader& h, std::vector<SessionUser> users = {});

class DurableJournal {
 public:
  // Opens (or creates) config.journalDir; `scene` and `sceneDir` make a new session's header and
  // are ignored when a journal exists (its own scene wins; a note says so on `log`). Throws
  // JournalError with a message for the operator (a journal of other users, a newer version).
  static std::unique_ptr<DurableJournal> open(const ServerConfig& config, Scene scene,
                                              const std::filesystem::path& sceneDir, std::ostream& log);
  // The session to serve (once) and the session time it resumes at.
  Session takeSession();
  TimeUs resumeTimeUs() const { return resumeUs_; }
  // The server's InputObserver: appends the input; a durable one is synced before returning.
  // A failed write returns the error to send instead of the acknowledgement.
  std::optional<protocol::ProtocolError> onAccepted(const AcceptedInput& in);
  InputObserver observer();
  // Writes a snapshot of `s` after the last appended record (atomically) and syncs the journal.
  void writeSnapshot(const Session& s);
  std::uint64_t snapshotEvery = 1000;  // records between snapshots
  const std::filesystem::path& dir() const { return dir_; }
  // What recovery found, for the log and tests: records applied, the cut tail, the snapshot used.
  std::string recoveryReport;

 private:
  DurableJournal() = default;
  std::filesystem::path dir_;
  std::optional<Session> session_;
  std::optional<JournalWriter> writer_;
  TimeUs resumeUs_ = 0;
  TimeUs lastTimeUs_ = 0;
  std::uint64_t sinceSnapshot_ = 0;
};

}  // namespace lensroom::server
