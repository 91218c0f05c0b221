#include "server/durable.h"

#include <fstream>
#include <ostream>
#include <sstream>

#include "protocol/json_reader.h"
#include "protocol/version.h"
#include "renderer/core/scene_file.h"

namespace lensroom::server {

namespace fs = std::filesystem;

namespace {

std::string rec(std::uint64_t n) { return "record " + std::to_string(n) + ": "; }

}  // namespace

nlohmann::json journalHeaderJson(const Scene& scene, const fs::path& sceneDir,
                                 const std::vector<SessionUser>& users, const ServerConfig& c) {
  nlohmann::json u = nlohmann::json::array();
  for (const auto& su : users) u.push_back({{"id", su.id}, {"name", su.name}, {"role", su.role}});
  nlohmann::json h = {{"type", "lensroom-journal"},
                      {"protocol", protocol::kProtocolVersion},
                      {"server", std::string(protocol::projectVersion())},
                      {"scene", sceneToJson(scene)},
                      {"scene_dir", sceneDir.lexically_normal().string()},  // the server passes an absolute one
                      {"users", std::move(u)},
                      {"render",
                       {{"step", c.step},
                        {"jpeg_quality", c.jpegQuality},
                        {"jpeg_subsample", c.jpegSubsample},
                        {"renderer", c.renderer}}}};
  // Only when configured, so that a journal of the default table reads as before.
  if (!c.authorityRules.empty()) h["authority"] = authorityRulesToJson(c.authorityRules);
  return h;
}

JournalHeader parseJournalHeader(const JournalRecord& r) {
  if (r.kind != RecordKind::Header) throw JournalError(rec(r.number) + "not a session header");
  JournalHeader h;
  try {
    const auto doc = nlohmann::json::parse(r.json);
    if (doc.value("type", "") != "lensroom-journal") throw JournalError(rec(0) + "not a Lensroom session header");
    h.protocol = doc.at("protocol").get<int>();
    if (h.protocol > protocol::kProtocolVersion) {
      throw JournalError(rec(0) + "recorded with protocol " + std::to_string(h.protocol) + " (server " +
                         doc.value("server", "?") + "); this build speaks protocol " +
                         std::to_string(protocol::kProtocolVersion));
    }
    if (h.protocol < 1) throw JournalError(rec(0) + "protocol " + std::to_string(h.protocol) + " does not exist");
    h.server = doc.value("server", "");
    h.scene = doc.at("scene");
    h.sceneDir = doc.at("scene_dir").get<std::string>();
    for (const auto& u : doc.at("users")) {
      h.users.push_back({u.at("id").get<std::string>(), u.at("name").get<std::string>(),
                         u.at("role").get<std::string>(), ""});
    }
    h.render = doc.at("render");
    if (doc.contains("authority")) {
      h.authority = authorityRulesFromJson(JsonReader(doc["authority"], "/authority"));
    }
  } catch (const JsonPathError& e) {
    throw JournalError(rec(0) + "bad session header: " + e.what());
  } catch (const nlohmann::json::exception& e) {
    throw JournalError(rec(0) + "bad session header: " + e.what());
  }
  return h;
}

bool isDurableInput(const protocol::Body& b) {
  return !protocol::isContinuous(b) && !std::holds_alternative<protocol::Subscribe>(b);
}

std::set<std::uint64_t> scanRestores(const std::vector<JournalRecord>& records) {
  std::set<std::uint64_t> out;
  for (const auto& r : records) {
    if (r.kind != RecordKind::Restore) continue;
    try {
      const auto doc = nlohmann::json::parse(r.json);
      if (!doc.at("snapshot_record").is_null()) out.insert(doc.at("snapshot_record").get<std::uint64_t>());
    } catch (const nlohmann::json::exception& e) {
      throw JournalError(rec(r.number) + "bad restore marker: " + e.what());
    }
  }
  return out;
}

std::vector<ViewId> JournalApplier::apply(const JournalRecord& r) {
  std::vector<ViewId> dirty;
  if (r.kind == RecordKind::Input) {
    const auto parsed = protocol::parseClientMessage(r.json);
    if (!parsed.message) {
      throw JournalError(rec(r.number) + "the recorded input is not valid protocol " +
                         std::to_string(protocol::kProtocolVersion) + " (" +
                         protocol::errorCodeName(parsed.error.code) + ": " + parsed.error.message + ")");
    }
    if (session_.user(r.user) == nullptr) throw JournalError(rec(r.number) + "unknown user \"" + r.user + "\"");
    const ApplyResult res = session_.apply(r.user, parsed.message->body, r.timeUs);
    if (!res.ok()) {
      // The input was accepted when it was recorded: a refusal now means this journal does not
      // describe this session (edited, or recorded by a build that decides differently).
      throw JournalError(rec(r.number) + "the recorded " + parsed.message->type + " of \"" + r.user +
                         "\" is refused on replay (" + protocol::errorCodeName(res.error->code) + ": " +
                         res.error->message + "); the journal does not match this session");
    }
    dirty = res.dirtyViews;
  } else if (r.kind == RecordKind::Header) {
    throw JournalError(rec(r.number) + "a second session header");
  } else {
    dirty = session_.viewIds();  // a restart: every view renders again
  }
  if (roundTrips_.count(r.number) != 0) session_.restoreSnapshot(session_.snapshotJson(), sceneDir_);
  return dirty;
}

Session sessionFromHeader(const JournalHeader& h, std::vector<SessionUser> users) {
  if (users.empty()) {
    users = h.users;
    for (auto& u : users) u.token = "replay-" + u.id;  // replays authenticate nobody
  }
  try {
    return Session(sceneFromJson(h.scene, h.sceneDir), std::move(users), AuthorityTable::withOverrides(h.authority));
  } catch (const std::exception& e) {
    throw JournalError(rec(0) + "cannot rebuild the session: " + e.what());
  }
}

// ---- the server's journal -----------------------------------------------------------------

std::unique_ptr<DurableJournal> DurableJournal::open(const ServerConfig& config, Scene scene,
                                                     const fs::path& sceneDir, std::ostream& log) {
  std::unique_ptr<DurableJournal> d(new DurableJournal);
  d->dir_ = config.journalDir;
  std::vector<SessionUser> users;
  for (const auto& u : config.users) users.push_back({u.id, u.name, u.role, u.token});
  fs::create_directories(d->dir_);
  const fs::path jpath = d->dir_ / kJournalFileName;
  const fs::path spath = d->dir_ / kSnapshotFileName;
  if (!fs::exists(jpath)) {
    const nlohmann::json header = journalHeaderJson(scene, sceneDir, users, config);
    d->session_.emplace(std::move(scene), users, AuthorityTable::withOverrides(config.authorityRules));
    d->writer_.emplace(JournalWriter::create(jpath, 0, header));
    d->recoveryReport = "journal: new session in " + jpath.string();
    log << d->recoveryReport << "\n";
    return d;
  }

  JournalReadResult j = readJournal(jpath);
  if (j.records.empty()) {
    throw JournalError(jpath.string() + ": " + j.tailError.value_or("no session header") +
                       "; the journal has no readable session header (move it away to start a new session)");
  }
  const JournalHeader h = parseJournalHeader(j.records.front());
  // The journal's users must be the config's (ids, names and roles): a journal of other users is
  // another session, never silently merged.
  bool same = h.users.size() == users.size();
  for (std::size_t i = 0; same && i < users.size(); ++i) {
    same = h.users[i].id == users[i].id && h.users[i].role == users[i].role;
  }
  if (!same) {
    std::string list;
    for (const auto& u : h.users) list += (list.empty() ? "" : ", ") + u.id + " (" + u.role + ")";
    throw JournalError(jpath.string() + " is a session of the users " + list +
                       ", not of the configured ones; configure those users or move the journal away");
  }
  // Its authority rules too: the recorded inputs were accepted under them, and the same session
  // under other rules is another session.
  if (authorityRulesToJson(h.authority) != authorityRulesToJson(config.authorityRules)) {
    throw JournalError(jpath.string() + " was recorded under the authority rules " +
                       authorityRulesToJson(h.authority).dump() + ", not the configured ones " +
                       authorityRulesToJson(config.authorityRules).dump() +
                       "; configure those rules or move the journal away");
  }
  std::ostringstream report;
  report << "journal: " << jpath.string() << ": " << j.records.size() << " records";
  std::uint64_t lastGood = j.records.back().number;
  if (j.tailError) {
    const fs::path cut = jpath.string() + ".cut-" + std::to_string(*j.badRecord);
    {
      std::ifstream in(jpath, std::ios::binary);
      in.seekg(static_cast<std::streamoff>(j.goodBytes));
      std::ostringstream bytes;
      bytes << in.rdbuf();
      writeFileAtomic(cut, bytes.str());
    }
    report << "; the tail is cut at " << *j.tailError << " (" << (j.fileBytes - j.goodBytes)
           << " bytes kept in " << cut.filename().string() << "); the session resumes after record " << lastGood;
  }
  Session session = sessionFromHeader(h, users);
  // The snapshot used (no std::optional: GCC 12 warns maybe-uninitialized through it).
  bool haveSnap = false;
  std::uint64_t snapRecord = 0;
  std::size_t first = 1;
  if (fs::exists(spath)) {
    try {
      std::ifstream in(spath);
      const auto snap = nlohmann::json::parse(in);
      const auto n = snap.at("record").get<std::uint64_t>();
      if (n > lastGood) {
        report << "; snapshot.json is after record " << n << ", past the readable journal: not used";
      } else {
        session.restoreSnapshot(snap.at("session"), h.sceneDir);
        snapRecord = n;
        haveSnap = true;
        first = static_cast<std::size_t>(n) + 1;
        report << "; snapshot after record " << n;
      }
    } catch (const std::exception& e) {
      // The snapshot is only a shortcut: the journal alone rebuilds the session.
      report << "; snapshot.json unreadable (" << e.what() << "): rebuilt from the journal alone";
      session = sessionFromHeader(h, users);
      haveSnap = false;
      first = 1;
    }
  }
  std::vector<JournalRecord> tail(j.records.begin() + static_cast<std::ptrdiff_t>(first), j.records.end());
  // Earlier restarts' round trips at records after the snapshot (a replay makes them too).
  std::set<std::uint64_t> trips;
  for (std::uint64_t t : scanRestores(j.records)) {
    if (!haveSnap || t > snapRecord) trips.insert(t);
  }
  JournalApplier applier(session, h.sceneDir, trips);
  std::uint64_t applied = 0;
  for (const auto& r : tail) {
    applier.apply(r);  // a record refused here stops the start: the journal does not fit
    ++applied;
  }
  report << "; " << applied << " records applied after " << (haveSnap ? "the snapshot" : "the header");
  d->resumeUs_ = j.records.back().timeUs;
  d->lastTimeUs_ = d->resumeUs_;
  d->writer_.emplace(JournalWriter::resume(jpath, j.goodBytes, lastGood + 1));
  const nlohmann::json marker = {
      {"snapshot_record", haveSnap ? nlohmann::json(snapRecord) : nlohmann::json(nullptr)},
      {"resumed_after", lastGood},
      {"cut", j.tailError ? nlohmann::json(*j.tailError) : nlohmann::json(nullptr)}};
  d->writer_->append(RecordKind::Restore, d->resumeUs_, "", marker.dump(), true);
  d->session_.emplace(std::move(session));
  d->recoveryReport = report.str();
  log << d->recoveryReport << std::endl;
  return d;
}

Session DurableJournal::takeSession() {
  if (!session_) throw std::logic_error("DurableJournal::takeSession called twice");
  Session s = std::move(*session_);
  session_.reset();
  return s;
}

std::optional<protocol::ProtocolError> DurableJournal::onAccepted(const AcceptedInput& in) {
  try {
    const bool durable = isDurableInput(in.message->body);
    writer_->append(RecordKind::Input, in.timeUs, in.userId, in.message->raw.dump(), durable);
    lastTimeUs_ = in.timeUs;
    if (++sinceSnapshot_ >= snapshotEvery && in.session != nullptr) writeSnapshot(*in.session);
    return std::nullopt;
  } catch (const std::exception& e) {
    return protocol::ProtocolError{protocol::ErrorCode::Internal, "",
                                   std::string("applied but not durable: ") + e.what(), ""};
  }
}

InputObserver DurableJournal::observer() {
  return [this](const AcceptedInput& in) { return onAccepted(in); };
}

void DurableJournal::writeSnapshot(const Session& s) {
  // The journal first: a snapshot never covers records that are not on disk.
  writer_->sync();
  const nlohmann::json doc = {{"format", "lensroom-snapshot"},
                              {"version", 1},
                              {"record", writer_->nextNumber() - 1},
                              {"time_us", lastTimeUs_},
                              {"session", s.snapshotJson()}};
  writeFileAtomic(dir_ / kSnapshotFileName, doc.dump());
  sinceSnapshot_ = 0;
}

}  // namespace lensroom::server
