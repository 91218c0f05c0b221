#pragma once
// Durable sessions: the server's journal directory, recovery on start, and the one
// interpretation of journal records that recovery and replay share.
//
// A journal directory holds the journal's segments (`journal.lrj`, the first, then
// `journal.N.lrj` starting at record N; server/journal.h) and `snapshot.json` (the session after
// some record, written atomically). Every `snapshotEvery` records the server starts a new segment
// (the session header again and a checkpoint: the session so far) and writes the snapshot; then
// only the newest `journal_retain_segments` segments are kept. On start:
//  * no journal: a new session; the journal is created with a header record holding the scene,
//    the users (ids, names, roles; never tokens) and the render settings.
//  * a journal: the session is rebuilt from the newest usable of: the snapshot, a segment's
//    checkpoint, the header (first segment only), plus every readable record after it, read one
//    at a time. A torn or corrupt tail is reported with its record number, kept aside
//    (`<segment>.cut-N`) and cut off, so appends continue after the last good record. A restore
//    marker is appended. The session clock resumes at the last record's time (downtime does not
//    pass on the session clock).
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/config.h"
#include "server/journal.h"
#include "server/server.h"
#include "server/session.h"

namespace lensroom::server {

inline constexpr const char* kJournalFileName = "journal.lrj";
inline constexpr const char* kSnapshotFileName = "snapshot.json";
// The segment whose first record is `base`: journal.lrj for 0, else journal.<base>.lrj.
std::string segmentFileName(std::uint64_t base);
// The segments in `dir` by base (other names, e.g. `.cut-N` files, are not segments).
std::vector<std::pair<std::uint64_t, std::filesystem::path>> listSegments(
    const std::filesystem::path& dir);
// Every retained segment of a journal directory (or the one file given) as one read: records of
// the segments in order, the chain ending at the first bad record, gap or foreign segment
// (tailError). A chain that does not start at record 0 starts from its first segment's checkpoint.
JournalReadResult readJournalChain(const std::filesystem::path& dirOrFile);

// The session header (record 0).
struct JournalHeader {
  int protocol = 0;
  std::string server;
  nlohmann::json scene;            // a scene document
  std::filesystem::path sceneDir;  // resolves its relative dataset paths
  std::vector<SessionUser> users;  // tokens empty
  nlohmann::json render;           // step, jpeg_quality, jpeg_subsample, renderer
  std::vector<Rule> authority;     // the config's authority rules (over the defaults)
  SessionLimits limits;            // the config's per-user limits (absent: the defaults)
};
nlohmann::json journalHeaderJson(const Scene& scene, const std::filesystem::path& sceneDir,
                                 const std::vector<SessionUser>& users, const ServerConfig& config);
// Throws JournalError "record N: ..." (newer protocol, missing members, a user id that is not
// protocol::isValidUserId, JSON nested too deep).
JournalHeader parseJournalHeader(const JournalRecord& r);
// The session document of a checkpoint record; throws JournalError "record N: ...".
nlohmann::json parseCheckpoint(const JournalRecord& r);

// Records are durable (fsync'ed before the acknowledgement) when they are acknowledged and change
// session state: every input but the continuous ones (poses, nudges, camera, scrolls) and
// subscribe (which changes only what a connection receives).
bool isDurableInput(const protocol::Body& b);

// Applies journal records to a session in order. Segment headers and checkpoints change nothing.
// Inputs are parsed again (protocol validation) and applied at their session time; an input that
// fails validation, or that the session refuses (it was accepted when recorded), is an error:
// JournalError "record N: ...", and the session is left as it was after record N-1. Restore markers
// make the round trip through a snapshot at the record the restarted server's snapshot was taken
// after (`roundTrips`, from scanRestores()).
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
void noteRestore(const JournalRecord& r, std::set<std::uint64_t>& out);  // one record of it

// The session a header describes, users given (recovery: the config's, with tokens) or taken from
// the header with placeholder tokens (replay).
// Limits absent: the header's (a replay renders under the limits the session was recorded with).
Session sessionFromHeader(const JournalHeader& h, std::vector<SessionUser> users = {},
                          std::optional<SessionLimits> limits = std::nullopt);

class DurableJournal {
 public:
  // Opens (or creates, mode 0700) config.journalDir; `scene` and `sceneDir` make a new session's
  // header and are ignored when a journal exists (its own scene wins). Throws JournalError with a
  // message for the operator (a journal of other users, a newer version). Starts the sync thread.
  static std::unique_ptr<DurableJournal> open(const ServerConfig& config, Scene scene,
                                              const std::filesystem::path& sceneDir,
                                              std::ostream& log);
  ~DurableJournal();  // stops the sync thread; the writer syncs what is left
  DurableJournal(const DurableJournal&) = delete;
  DurableJournal& operator=(const DurableJournal&) = delete;
  // The session to serve (once) and the session time it resumes at.
  Session takeSession();
  TimeUs resumeTimeUs() const { return resumeUs_; }
  // The server's InputObserver (service thread, session lock held): appends the input (write(2),
  // no sync) and answers the record a durable input's ack waits for; every `snapshotEvery`
  // records it also starts a new segment. The sync thread syncs every record written so far in
  // one fdatasync, reports "durable up to N" to the listener, writes the snapshot and removes the
  // segments past `retainSegments`. A failed write returns the error to send instead of the ack.
  InputDisposition onAccepted(const AcceptedInput& in);
  InputObserver observer();
  // Syncs the journal and writes a snapshot of `s` after the last appended record (atomically);
  // synchronous (a clean stop).
  void writeSnapshot(const Session& s);
  std::uint64_t snapshotEvery = 1000;              // records between snapshots (and segments)
  std::size_t retainSegments = 2;                  // segments kept, the one appended to included
  std::chrono::microseconds batchSync{1'000'000};  // the longest an unacknowledged record waits
  const std::filesystem::path& dir() const { return dir_; }
  // What recovery found, for the log and tests: records applied, the cut tail, the snapshot used.
  std::string recoveryReport;
  JournalWriter& writerForTest() { return *writer_; }

 private:
  DurableJournal() = default;
  void startSyncThread();
  void syncMain();
  // Under the session lock: a new segment whose checkpoint is `s`; the snapshot file is left to
  // the sync thread.
  void checkpoint(const Session& s, TimeUs t);
  void writeSnapshotFile(std::uint64_t record, const std::string& doc);
  void pruneSegments();
  std::filesystem::path dir_;
  std::optional<Session> session_;
  std::optional<JournalWriter> writer_;
  std::string headerText_;  // the session header, repeated at the start of every segment
  TimeUs resumeUs_ = 0;
  TimeUs lastTimeUs_ = 0;
  std::uint64_t sinceSnapshot_ = 0;

  // The sync thread and what it is asked for (guarded by syncM_).
  std::thread syncThread_;
  std::mutex syncM_;
  std::condition_variable syncCv_;
  bool stopSync_ = false;
  bool syncFailed_ = false;
  std::uint64_t wanted_ = 0;    // the last durable record appended
  std::uint64_t reported_ = 0;  // the last record reported durable
  std::optional<std::pair<std::uint64_t, std::string>> pendingSnapshot_;  // record, document
  bool snapshotBusy_ = false;  // a checkpoint's snapshot is not written (and pruned) yet
  // The listener, called with listenerM_ held (so clearing it waits for a running report).
  std::mutex listenerM_;
  SyncListener listener_;
  std::mutex snapshotM_;  // one snapshot file write at a time, never an older over a newer
  std::optional<std::uint64_t> snapshotRecord_;
};

}  // namespace lensroom::server
