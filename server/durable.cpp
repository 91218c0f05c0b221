#include "server/durable.h"
#include "server/log.h"

#include <algorithm>
#include <fstream>
#include <iostream>
#include <ostream>
#include <sstream>

#include "protocol/json_reader.h"
#include "protocol/version.h"
#include "renderer/core/scene_file.h"

namespace lensroom::server {

namespace fs = std::filesystem;

namespace {

std::string rec(std::uint64_t n) {
  return "record " + std::to_string(n) + ": ";
}

// Ids become file names (replay) and map keys: the client rule, wherever they are read from.
void checkUserId(const std::string& id, std::uint64_t record) {
  if (!protocol::isValidUserId(id)) {
    throw JournalError(rec(record) + "user id " + protocol::quoteClient(id) + " is not " +
                       protocol::kUserIdRule);
  }
}

}  // namespace

nlohmann::json journalHeaderJson(const Scene& scene, const fs::path& sceneDir,
                                 const std::vector<SessionUser>& users, const ServerConfig& c) {
  nlohmann::json u = nlohmann::json::array();
  for (const auto& su : users) u.push_back({{"id", su.id}, {"name", su.name}, {"role", su.role}});
  nlohmann::json h = {
      {"type", "lensroom-journal"},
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
  const SessionLimits& l = c.sessionLimits;
  if (!(l == SessionLimits{})) {
    h["limits"] = {{"max_trace_poses", l.maxTracePoses},
                   {"max_sculpt_undo", l.maxSculptUndo},
                   {"max_viewport_pixels", l.maxViewportPixels},
                   {"control_grace_us", l.controlGraceUs}};
  }
  return h;
}

JournalHeader parseJournalHeader(const JournalRecord& r) {
  if (r.kind != RecordKind::Header) throw JournalError(rec(r.number) + "not a session header");
  JournalHeader h;
  try {
    const auto doc = parseJournalJson(r.json);
    // A string member or a fallback (find and get_ref: json::value() trips GCC 12's
    // -Wnull-dereference here).
    auto text = [&doc](const char* key, const char* fallback) {
      const auto it = doc.find(key);
      return it != doc.end() && it->is_string() ? it->get_ref<const std::string&>()
                                                : std::string(fallback);
    };
    if (!doc.is_object() || text("type", "") != "lensroom-journal") {
      throw JournalError(rec(r.number) + "not a Lensroom session header");
    }
    h.protocol = doc.at("protocol").get<int>();
    if (h.protocol > protocol::kProtocolVersion) {
      throw JournalError(rec(r.number) + "recorded with protocol " + std::to_string(h.protocol) +
                         " (server " + text("server", "?") + "); this build speaks protocol " +
                         std::to_string(protocol::kProtocolVersion));
    }
    if (h.protocol < 1)
      throw JournalError(rec(r.number) + "protocol " + std::to_string(h.protocol) +
                         " does not exist");
    h.server = text("server", "");
    h.scene = doc.at("scene");
    h.sceneDir = doc.at("scene_dir").get<std::string>();
    for (const auto& u : doc.at("users")) {
      const auto id = u.at("id").get<std::string>();
      checkUserId(id, r.number);
      SessionUser su;
      su.id = id;
      su.name = u.at("name").get<std::string>();
      su.role = u.at("role").get<std::string>();
      h.users.push_back(std::move(su));
    }
    h.render = doc.at("render");
    if (doc.contains("authority")) {
      h.authority = authorityRulesFromJson(JsonReader(doc["authority"], "/authority"));
    }
    if (doc.contains("limits")) {
      // Read back like a config: the same ranges.
      const JsonReader l(doc["limits"], "/limits");
      l.allowOnly(
          {"max_trace_poses", "max_sculpt_undo", "max_viewport_pixels", "control_grace_us"});
      h.limits.maxTracePoses = static_cast<std::size_t>(l.at("max_trace_poses").integer(1, 100000));
      h.limits.maxSculptUndo = static_cast<std::size_t>(l.at("max_sculpt_undo").integer(0, 100000));
      h.limits.maxViewportPixels =
          l.at("max_viewport_pixels").integer(256, std::int64_t{16384} * 16384);
      h.limits.controlGraceUs =
          l.at("control_grace_us").integer(0, std::int64_t{86400} * 1'000'000);
    }
  } catch (const JournalError& e) {
    const std::string what = e.what();
    if (what.rfind("record ", 0) == 0) throw;
    throw JournalError(rec(r.number) + "bad session header: " + what);
  } catch (const JsonPathError& e) {
    throw JournalError(rec(r.number) + "bad session header: " + e.what());
  } catch (const nlohmann::json::exception& e) {
    throw JournalError(rec(r.number) + "bad session header: " + e.what());
  }
  return h;
}

nlohmann::json parseCheckpoint(const JournalRecord& r) {
  if (r.kind != RecordKind::Checkpoint) throw JournalError(rec(r.number) + "not a checkpoint");
  try {
    nlohmann::json doc = parseJournalJson(r.json);
    if (!doc.is_object() || !doc.contains("session")) throw JournalError("no session");
    return std::move(doc["session"]);
  } catch (const std::exception& e) {
    throw JournalError(rec(r.number) + "bad checkpoint: " + e.what());
  }
}

std::string segmentFileName(std::uint64_t base) {
  return base == 0 ? std::string(kJournalFileName) : "journal." + std::to_string(base) + ".lrj";
}

std::vector<std::pair<std::uint64_t, fs::path>> listSegments(const fs::path& dir) {
  std::vector<std::pair<std::uint64_t, fs::path>> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n == kJournalFileName) {
      out.emplace_back(0, e.path());
      continue;
    }
    // journal.<digits>.lrj, digits without a leading zero: one name per base.
    if (n.size() < 13 || n.rfind("journal.", 0) != 0 || n.substr(n.size() - 4) != ".lrj") continue;
    const std::string digits = n.substr(8, n.size() - 12);
    if (digits.empty() || digits.size() > 19 || digits[0] == '0' ||
        !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      continue;
    }
    out.emplace_back(std::stoull(digits), e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

JournalReadResult readJournalChain(const fs::path& dirOrFile) {
  if (!fs::is_directory(dirOrFile)) return readJournal(dirOrFile);
  const auto segs = listSegments(dirOrFile);
  if (segs.empty())
    throw JournalError(dirOrFile.string() + ": no journal segments (journal.lrj, journal.N.lrj)");
  JournalReadResult out;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    JournalReadResult seg = readJournal(segs[i].second);
    if (i == 0) {
      out.formatVersion = seg.formatVersion;
      out.base = seg.base;
    }
    const std::string name = segs[i].second.filename().string();
    const std::uint64_t expected =
        out.records.empty() ? segs[i].first : out.records.back().number + 1;
    std::optional<std::string> why;
    if (seg.records.empty()) {
      why = name + ": " + seg.tailError.value_or("empty");
    } else if (seg.base != segs[i].first) {
      why = name + " starts at record " + std::to_string(seg.base);
    } else if (seg.base != expected) {
      why = name + " starts at record " + std::to_string(seg.base) + ", not at " +
            std::to_string(expected);
    } else if (i > 0 && seg.records.front().json != out.records.front().json) {
      why = name + " holds another session's header";
    } else if (seg.base > 0 && seg.records.size() < 2) {
      why = name + ": " + seg.tailError.value_or("no checkpoint");
    }
    if (why) {
      out.badRecord = expected;
      out.tailError = "record " + std::to_string(expected) + ": " + *why;
      break;
    }
    for (auto& r : seg.records) out.records.push_back(std::move(r));
    out.goodBytes = seg.goodBytes;
    out.fileBytes = seg.fileBytes;
    if (seg.tailError) {
      out.tailError = name + ": " + *seg.tailError;
      out.badRecord = seg.badRecord;
      break;
    }
  }
  return out;
}

bool isDurableInput(const protocol::Body& b) {
  return !protocol::isContinuous(b) && !std::holds_alternative<protocol::Subscribe>(b);
}

void noteRestore(const JournalRecord& r, std::set<std::uint64_t>& out) {
  if (r.kind != RecordKind::Restore) return;
  try {
    const auto doc = parseJournalJson(r.json);
    if (!doc.at("snapshot_record").is_null())
      out.insert(doc.at("snapshot_record").get<std::uint64_t>());
  } catch (const std::exception& e) {
    throw JournalError(rec(r.number) + "bad restore marker: " + e.what());
  }
}

std::set<std::uint64_t> scanRestores(const std::vector<JournalRecord>& records) {
  std::set<std::uint64_t> out;
  for (const auto& r : records) noteRestore(r, out);
  return out;
}

std::vector<ViewId> JournalApplier::apply(const JournalRecord& r) {
  std::vector<ViewId> dirty;
  if (r.kind == RecordKind::Input) {
    const auto parsed = protocol::parseClientMessage(r.json);
    if (!parsed.message) {
      throw JournalError(rec(r.number) + "the recorded input is not valid protocol " +
                         std::to_string(protocol::kProtocolVersion) + " (" +
                         protocol::errorCodeName(parsed.error.code) + ": " + parsed.error.message +
                         ")");
    }
    if (session_.user(r.user) == nullptr) {
      throw JournalError(rec(r.number) + "unknown user " + protocol::quoteClient(r.user));
    }
    const ApplyResult res = session_.apply(r.user, parsed.message->body, r.timeUs);
    if (!res.ok()) {
      // The input was accepted when it was recorded: a refusal now means this journal does not
      // describe this session (edited, or recorded by a build that decides differently).
      throw JournalError(rec(r.number) + "the recorded " + parsed.message->type + " of \"" +
                         r.user + "\" is refused on replay (" +
                         protocol::errorCodeName(res.error->code) + ": " + res.error->message +
                         "); the journal does not match this session");
    }
    dirty = res.dirtyViews;
  } else if (r.kind == RecordKind::Header || r.kind == RecordKind::Checkpoint) {
    // A segment's start (the reader allows them nowhere else): the session goes on unchanged.
  } else {
    dirty = session_.viewIds();  // a restart: every view renders again
  }
  if (roundTrips_.count(r.number) != 0)
    session_.restoreCheckpoint(session_.checkpointJson(), sceneDir_);
  return dirty;
}

Session sessionFromHeader(const JournalHeader& h, std::vector<SessionUser> users,
                          std::optional<SessionLimits> limits) {
  if (users.empty()) {
    users = h.users;
    for (auto& u : users) u.token = "replay-" + u.id;  // replays authenticate nobody
  }
  try {
    return Session(sceneFromJson(h.scene, h.sceneDir), std::move(users),
                   AuthorityTable::withOverrides(h.authority), limits.value_or(h.limits));
  } catch (const std::exception& e) {
    throw JournalError(rec(0) + "cannot rebuild the session: " + e.what());
  }
}

// ---- the server's journal -----------------------------------------------------------------

namespace {

// One segment as the first recovery pass found it.
struct SegmentScan {
  std::uint64_t base = 0;
  fs::path path;
  std::uint64_t records = 0;
  std::uint64_t last = 0;  // the last good record's number
  std::uint64_t goodBytes = 0, fileBytes = 0;
  std::optional<std::string> tailError;
  std::optional<std::uint64_t> badRecord;
};

std::string snapshotDocText(std::uint64_t record, TimeUs t, const std::string& session) {
  // Built around the session's text, dumped once for both the checkpoint and the snapshot file.
  return "{\"format\":\"lensroom-snapshot\",\"version\":1,\"record\":" + std::to_string(record) +
         ",\"time_us\":" + std::to_string(t) + ",\"session\":" + session + "}";
}

// Moves a whole segment aside: nothing in it was acknowledged (see open()).
void cutAside(const fs::path& p, std::uint64_t record, std::ostringstream& report) {
  const fs::path to = p.string() + ".cut-" + std::to_string(record);
  fs::rename(p, to);
  report << "; " << p.filename().string() << " set aside as " << to.filename().string();
}

}  // namespace

std::unique_ptr<DurableJournal> DurableJournal::open(const ServerConfig& config, Scene scene,
                                                     const fs::path& sceneDir, std::ostream& log) {
  std::unique_ptr<DurableJournal> d(new DurableJournal);
  d->dir_ = config.journalDir;
  d->retainSegments = static_cast<std::size_t>(std::max(1, config.journalRetainSegments));
  const std::vector<SessionUser> users = sessionUsers(config);
  const SessionLimits limits = config.sessionLimits;
  makePrivateDirectory(d->dir_, log);
  const fs::path spath = d->dir_ / kSnapshotFileName;
  const auto segs = listSegments(d->dir_);
  if (segs.empty()) {
    const fs::path jpath = d->dir_ / kJournalFileName;
    const nlohmann::json header = journalHeaderJson(scene, sceneDir, users, config);
    d->headerText_ = header.dump();
    d->session_.emplace(std::move(scene), users,
                        AuthorityTable::withOverrides(config.authorityRules), limits);
    d->writer_.emplace(JournalWriter::create(jpath, 0, header));
    d->recoveryReport = "journal: new session in " + jpath.string();
    log << d->recoveryReport << "\n";
    d->startSyncThread();
    return d;
  }

  // Pass 1, one record at a time: how far the chain of segments reads, and the restore markers
  // (a round trip at record N is made when N is applied, before its marker is read).
  std::ostringstream report;
  std::vector<SegmentScan> chain;
  std::set<std::uint64_t> restores;
  std::optional<JournalHeader> header;
  std::uint64_t total = 0;
  TimeUs lastTime = 0;
  std::size_t cutFrom = segs.size();  // segments from here on are not part of the session
  std::optional<std::string> chainCut;
  for (std::size_t i = 0; i < segs.size() && cutFrom == segs.size(); ++i) {
    JournalReader reader(segs[i].second);
    SegmentScan sc;
    sc.base = segs[i].first;
    sc.path = segs[i].second;
    JournalRecord r;
    std::set<std::uint64_t> found;
    TimeUs segTime = lastTime;
    std::optional<std::string> why;
    while (reader.next(r)) {
      if (reader.recordsRead() == 1) {
        const std::uint64_t expected = chain.empty() ? sc.base : chain.back().last + 1;
        if (r.number != sc.base || r.number != expected) {
          why = "starts at record " + std::to_string(r.number) + ", not at " +
                std::to_string(expected);
          break;
        }
        if (chain.empty()) {
          header = parseJournalHeader(r);
          d->headerText_ = r.json;
        } else if (r.json != d->headerText_) {
          why = "holds another session's header";
          break;
        }
      }
      noteRestore(r, found);
      sc.last = r.number;
      segTime = r.timeUs;
    }
    sc.records = reader.recordsRead();
    if (!why && (sc.records == 0 || (sc.base > 0 && sc.records < 2))) {
      why = reader.tailError().value_or("no session header");
    }
    if (why) {
      // Unusable as a whole: a segment is created with its header and checkpoint in one write
      // and synced before anything after them is acknowledged.
      if (chain.empty()) {
        throw JournalError(
            sc.path.string() + ": " + *why +
            "; the journal has no readable session header (move it away to start a new session)");
      }
      cutFrom = i;
      chainCut = sc.path.filename().string() + " " + *why;
      break;
    }
    sc.goodBytes = reader.goodBytes();
    sc.fileBytes = reader.fileBytes();
    sc.tailError = reader.tailError();
    sc.badRecord = reader.badRecord();
    restores.insert(found.begin(), found.end());
    total += sc.records;
    lastTime = segTime;
    chain.push_back(sc);
    if (sc.tailError) cutFrom = i + 1;  // nothing after a bad record follows from it
  }
  const JournalHeader& h = *header;
  const SegmentScan& active = chain.back();
  const std::uint64_t lastGood = active.last;
  const fs::path jpath = active.path;

  // The journal's users must be the config's (ids, names and roles): a journal of other users is
  // another session, never silently merged.
  bool same = h.users.size() == users.size();
  for (std::size_t i = 0; same && i < users.size(); ++i) {
    same = h.users[i].id == users[i].id && h.users[i].role == users[i].role;
  }
  if (!same) {
    std::string list;
    for (const auto& u : h.users) list += (list.empty() ? "" : ", ") + u.id + " (" + u.role + ")";
    throw JournalError(
        jpath.string() + " is a session of the users " + list +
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
  report << "journal: " << jpath.string() << ": " << total << " records";
  if (chain.size() > 1 || chain.front().base > 0) {
    report << " in " << chain.size() << " segments from record " << chain.front().base;
  }
  if (active.tailError) {
    const fs::path cut = jpath.string() + ".cut-" + std::to_string(*active.badRecord);
    {
      std::ifstream in(jpath, std::ios::binary);
      in.seekg(static_cast<std::streamoff>(active.goodBytes));
      std::ostringstream bytes;
      bytes << in.rdbuf();
      writeFileAtomic(cut, bytes.str());
    }
    report << "; the tail is cut at " << *active.tailError << " ("
           << (active.fileBytes - active.goodBytes) << " bytes kept in " << cut.filename().string()
           << "); the session resumes after record " << lastGood;
  }
  if (chainCut) report << "; the journal ends before " << *chainCut;
  for (std::size_t i = cutFrom; i < segs.size(); ++i)
    cutAside(segs[i].second, lastGood + 1, report);

  // Pass 2: the newest state to start from, then every record after it, one at a time.
  Session session = sessionFromHeader(h, users, limits);
  std::uint64_t from = 1;  // the first record to apply
  bool started = false;
  std::string startName = "the header";
  std::optional<std::uint64_t> snapRecord;
  if (fs::exists(spath)) {
    try {
      std::ifstream in(spath, std::ios::binary);
      const auto snap = parseJournalJson(in);
      const auto n = snap.at("record").get<std::uint64_t>();
      if (n > lastGood) {
        report << "; snapshot.json is after record " << n
               << ", past the readable journal: not used";
      } else if (n + 1 < chain.front().base) {
        report << "; snapshot.json is after record " << n
               << ", before the retained segments: not used";
      } else {
        Session s = sessionFromHeader(h, users, limits);
        s.restoreCheckpoint(snap.at("session"), h.sceneDir);
        // A newer checkpoint (a segment after the snapshot) is preferred below.
        if (n + 1 >= active.base) {
          session = std::move(s);
          from = n + 1;
          started = true;
          snapRecord = n;
          startName = "the snapshot";
          report << "; snapshot after record " << n;
        }
      }
    } catch (const std::exception& e) {
      // The snapshot is only a shortcut: the journal rebuilds the session.
      report << "; snapshot.json unreadable (" << e.what() << "): not used";
    }
  }
  for (std::size_t i = chain.size(); !started && i-- > 0;) {
    if (chain[i].base == 0) break;
    try {
      JournalReader reader(chain[i].path);
      JournalRecord r;
      reader.next(r);
      if (!reader.next(r)) throw JournalError("no checkpoint");
      Session s = sessionFromHeader(h, users, limits);
      s.restoreCheckpoint(parseCheckpoint(r), h.sceneDir);
      session = std::move(s);
      from = chain[i].base;
      snapRecord = chain[i].base - 1;
      started = true;
      startName = "the checkpoint";
      report << "; checkpoint after record " << *snapRecord << " ("
             << chain[i].path.filename().string() << ")";
    } catch (const std::exception& e) {
      report << "; the checkpoint of " << chain[i].path.filename().string() << " is unusable ("
             << e.what() << ")";
    }
  }
  if (!started && chain.front().base > 0) {
    throw JournalError(
        jpath.string() + ": no usable snapshot or checkpoint, and the segments before record " +
        std::to_string(chain.front().base) + " are gone; the session cannot be rebuilt");
  }
  // Earlier restarts' round trips at records after the start (a replay makes them too).
  std::set<std::uint64_t> trips;
  for (std::uint64_t t : restores) {
    if (t >= from) trips.insert(t);
  }
  JournalApplier applier(session, h.sceneDir, trips);
  std::uint64_t applied = 0;
  for (const auto& sc : chain) {
    if (sc.last < from) continue;
    JournalReader reader(sc.path);
    JournalRecord r;
    while (reader.next(r) && r.number <= sc.last) {
      if (r.number < from) continue;
      applier.apply(r);  // a record refused here stops the start: the journal does not fit
      ++applied;
    }
  }
  report << "; " << applied << " records applied after " << startName;
  d->resumeUs_ = lastTime;
  d->lastTimeUs_ = d->resumeUs_;
  d->writer_.emplace(JournalWriter::resume(jpath, active.goodBytes, lastGood + 1));
  const nlohmann::json marker = {
      {"snapshot_record", snapRecord ? nlohmann::json(*snapRecord) : nlohmann::json(nullptr)},
      {"resumed_after", lastGood},
      {"cut", active.tailError ? nlohmann::json(*active.tailError) : nlohmann::json(nullptr)}};
  d->writer_->append(RecordKind::Restore, d->resumeUs_, "", marker.dump(), true);
  d->writer_->sync();
  d->session_.emplace(std::move(session));
  d->recoveryReport = report.str();
  log << d->recoveryReport << std::endl;
  d->startSyncThread();
  return d;
}

DurableJournal::~DurableJournal() {
  if (syncThread_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(syncM_);
      stopSync_ = true;
    }
    syncCv_.notify_all();
    syncThread_.join();
  }
}

Session DurableJournal::takeSession() {
  if (!session_) throw std::logic_error("DurableJournal::takeSession called twice");
  Session s = std::move(*session_);
  session_.reset();
  return s;
}

void DurableJournal::startSyncThread() {
  reported_ = writer_->syncedThrough();
  wanted_ = reported_;
  syncThread_ = std::thread([this] { syncMain(); });
}

InputDisposition DurableJournal::onAccepted(const AcceptedInput& in) {
  InputDisposition out;
  try {
    const bool durable = isDurableInput(in.message->body);
    const std::uint64_t n =
        writer_->append(RecordKind::Input, in.timeUs, in.userId, in.message->raw.dump(), durable);
    lastTimeUs_ = in.timeUs;
    if (durable) {
      out.waitForRecord = n;
      {
        std::lock_guard<std::mutex> lock(syncM_);
        wanted_ = std::max(wanted_, n);
      }
      syncCv_.notify_one();
    }
    if (++sinceSnapshot_ >= snapshotEvery && in.session != nullptr) {
      bool busy = false;
      {
        std::lock_guard<std::mutex> lock(syncM_);
        busy = snapshotBusy_;
      }
      // One checkpoint at a time: segments never pile up beyond retainSegments + 1 while the sync
      // thread writes the last snapshot.
      if (!busy) checkpoint(*in.session, in.timeUs);
    }
  } catch (const std::exception& e) {
    out.waitForRecord.reset();
    out.error = protocol::ProtocolError{protocol::ErrorCode::Internal, "",
                                        std::string("applied but not durable: ") + e.what(), ""};
  }
  return out;
}

void DurableJournal::checkpoint(const Session& s, TimeUs t) {
  sinceSnapshot_ = 0;
  const std::uint64_t record = writer_->nextNumber() - 1;
  const std::string session = s.checkpointJson().dump();
  const std::string doc = snapshotDocText(record, t, session);
  try {
    writer_->rotate(dir_ / segmentFileName(record + 1), t, headerText_, doc);
  } catch (const std::exception& e) {
    // The segment appended to goes on; the next checkpoint tries again.
    logger().error("journal: cannot start a new segment ({})", e.what());
  }
  {
    std::lock_guard<std::mutex> lock(syncM_);
    pendingSnapshot_.emplace(record, doc);
    snapshotBusy_ = true;
  }
  syncCv_.notify_one();
}

void DurableJournal::syncMain() {
  std::unique_lock<std::mutex> lock(syncM_);
  for (;;) {
    syncCv_.wait_for(lock, batchSync, [&] {
      return stopSync_ || (!syncFailed_ && (wanted_ > reported_ || pendingSnapshot_));
    });
    // Stopping: what was asked for is done first (a last snapshot, the acks it would release).
    if (stopSync_ && (syncFailed_ || (wanted_ <= reported_ && !pendingSnapshot_))) return;
    if (syncFailed_) continue;
    auto snap = std::move(pendingSnapshot_);
    pendingSnapshot_.reset();
    lock.unlock();
    // Every record written so far, in one fdatasync (group commit); appends go on meanwhile.
    SyncReport rep;
    try {
      rep.upTo = writer_->sync();
    } catch (const std::exception& e) {
      rep.upTo = writer_->syncedThrough();
      rep.error = e.what();
    }
    bool news = false;
    {
      std::lock_guard<std::mutex> l(syncM_);
      news = rep.error || rep.upTo > reported_;
    }
    if (news) {
      std::lock_guard<std::mutex> l(listenerM_);
      if (listener_) listener_(rep);
    }
    if (snap && !rep.error) {
      try {
        writeSnapshotFile(snap->first, snap->second);
        pruneSegments();
      } catch (const std::exception& e) {
        logger().error("journal: snapshot after record {} failed: {}", snap->first, e.what());
      }
    }
    lock.lock();
    if (snap) snapshotBusy_ = false;
    reported_ = std::max(reported_, rep.upTo);
    if (rep.error) syncFailed_ = true;
  }
}

InputObserver DurableJournal::observer() {
  InputObserver o;
  o.accept = [this](const AcceptedInput& in) { return onAccepted(in); };
  o.listen = [this](SyncListener l) {
    std::lock_guard<std::mutex> lock(listenerM_);
    listener_ = std::move(l);
  };
  o.counters = [this] {
    const auto [records, bytes] = writer_->written();
    return JournalCounters{records, bytes};
  };
  return o;
}

void DurableJournal::writeSnapshotFile(std::uint64_t record, const std::string& doc) {
  std::lock_guard<std::mutex> lock(snapshotM_);
  if (snapshotRecord_ && *snapshotRecord_ > record) return;  // a newer one is there already
  writeFileAtomic(dir_ / kSnapshotFileName, doc);
  snapshotRecord_ = record;
}

void DurableJournal::pruneSegments() {
  const auto segs = listSegments(dir_);
  const fs::path active = writer_->path();
  // The snapshot covers every segment but the newest; keep the newest retainSegments.
  for (std::size_t i = 0; i + retainSegments < segs.size(); ++i) {
    if (segs[i].second == active) break;
    std::error_code ec;
    fs::remove(segs[i].second, ec);
    if (ec) logger().warn("journal: cannot remove {}: {}", segs[i].second.string(), ec.message());
  }
}

void DurableJournal::writeSnapshot(const Session& s) {
  // The journal first: a snapshot never covers records that are not on disk.
  const std::uint64_t record = writer_->sync();
  writeSnapshotFile(record, snapshotDocText(record, lastTimeUs_, s.checkpointJson().dump()));
  sinceSnapshot_ = 0;
}

}  // namespace lensroom::server
