#include "server/journal.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <ostream>
#include <sstream>

namespace lensroom::server {

namespace {

void putU16(std::vector<std::uint8_t>& b, std::uint16_t v) {
  for (int i = 0; i < 2; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void putU32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void putU64(std::vector<std::uint8_t>& b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
std::uint64_t getLE(const std::uint8_t* p, int n) {
  std::uint64_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

std::uint32_t crcOf(const std::uint8_t* p, std::size_t n) {
  uLong c = crc32(0L, Z_NULL, 0);
  // zlib takes uInt lengths; payloads are capped far below 4 GiB.
  return static_cast<std::uint32_t>(crc32(c, p, static_cast<uInt>(n)));
}

std::string errnoText(const std::string& what, const std::filesystem::path& p) {
  return what + " " + p.string() + ": " + std::strerror(errno);
}

std::string hex32(std::uint32_t v) {
  std::ostringstream o;
  o << "0x" << std::hex << v;
  return o.str();
}

}  // namespace

std::vector<std::uint8_t> encodeRecord(const JournalRecord& r) {
  if (r.user.size() > 0xffff) throw JournalError("journal: user id longer than 65535 bytes");
  std::vector<std::uint8_t> payload;
  payload.reserve(kJournalFixedPayloadBytes + r.user.size() + r.json.size());
  putU64(payload, r.number);
  putU64(payload, static_cast<std::uint64_t>(r.timeUs));
  payload.push_back(static_cast<std::uint8_t>(r.kind));
  payload.push_back(r.flags);
  putU16(payload, static_cast<std::uint16_t>(r.user.size()));
  payload.insert(payload.end(), r.user.begin(), r.user.end());
  payload.insert(payload.end(), r.json.begin(), r.json.end());
  if (payload.size() > kJournalMaxPayloadBytes) {
    throw JournalError("journal: record " + std::to_string(r.number) + " is larger than " +
                       std::to_string(kJournalMaxPayloadBytes) + " bytes");
  }
  std::vector<std::uint8_t> out;
  out.reserve(kJournalRecordHeadBytes + payload.size());
  putU32(out, static_cast<std::uint32_t>(payload.size()));
  putU32(out, crcOf(payload.data(), payload.size()));
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

nlohmann::json parseJournalJson(const std::string& text) {
  // The callback runs as the parser descends, before a deep value exists anywhere.
  return nlohmann::json::parse(text, [](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
    if (depth >= kJournalMaxJsonDepth) {  // 0 at the top level
      throw JournalError("JSON nested deeper than " + std::to_string(kJournalMaxJsonDepth) +
                         " levels");
    }
    return true;
  });
}

nlohmann::json parseJournalJson(std::istream& in) {
  std::ostringstream text;
  text << in.rdbuf();
  return parseJournalJson(text.str());
}

JournalReader::JournalReader(const std::filesystem::path& path) : path_(path) {
  // O_NOFOLLOW is not needed for reading: a link is only followed to be read, never written.
  in_.open(path, std::ios::binary);
  if (!in_) throw JournalError("cannot open journal " + path.string());
  in_.seekg(0, std::ios::end);
  fileBytes_ = static_cast<std::uint64_t>(std::max<std::streamoff>(0, in_.tellg()));
  in_.seekg(0);
  std::uint8_t pre[kJournalPreambleBytes];
  if (fileBytes_ < kJournalPreambleBytes || !in_.read(reinterpret_cast<char*>(pre), sizeof pre) ||
      std::memcmp(pre, kJournalMagic, 8) != 0) {
    throw JournalError(path.string() + ": not a Lensroom journal (no LRJOURNL preamble)");
  }
  version_ = static_cast<std::uint32_t>(getLE(pre + 8, 4));
  if (version_ > kJournalFormatVersion || version_ == 0) {
    throw JournalError(path.string() + ": journal format version " + std::to_string(version_) +
                       " (this build reads version " + std::to_string(kJournalFormatVersion) + ")");
  }
  goodBytes_ = kJournalPreambleBytes;
}

void JournalReader::fail(const std::string& why) {
  done_ = true;
  badRecord_ = count_ == 0 ? base_ : base_ + count_;
  tailError_ = "record " + std::to_string(*badRecord_) + " at byte " + std::to_string(goodBytes_) +
               ": " + why;
}

bool JournalReader::next(JournalRecord& r) {
  if (done_) return false;
  const std::uint64_t left = fileBytes_ - goodBytes_;
  if (left == 0) {
    done_ = true;
    return false;
  }
  if (left < kJournalRecordHeadBytes) {
    fail("torn record head (" + std::to_string(left) + " of " +
         std::to_string(kJournalRecordHeadBytes) + " bytes)");
    return false;
  }
  std::uint8_t head[kJournalRecordHeadBytes];
  in_.seekg(static_cast<std::streamoff>(goodBytes_));
  if (!in_.read(reinterpret_cast<char*>(head), sizeof head)) {
    fail("unreadable record head");
    return false;
  }
  const auto len = static_cast<std::uint32_t>(getLE(head, 4));
  const auto crc = static_cast<std::uint32_t>(getLE(head + 4, 4));
  if (len > kJournalMaxPayloadBytes || len < kJournalFixedPayloadBytes) {
    fail("impossible payload length " + std::to_string(len));
    return false;
  }
  if (left - kJournalRecordHeadBytes < len) {
    fail("torn record (" + std::to_string(left - kJournalRecordHeadBytes) + " of " +
         std::to_string(len) + " payload bytes)");
    return false;
  }
  buf_.resize(len);  // one record at a time: at most kJournalMaxPayloadBytes held
  if (!in_.read(reinterpret_cast<char*>(buf_.data()), len)) {
    fail("unreadable record");
    return false;
  }
  const std::uint8_t* p = buf_.data();
  const std::uint32_t actual = crcOf(p, len);
  if (actual != crc) {
    fail("checksum mismatch (stored " + hex32(crc) + ", computed " + hex32(actual) + ")");
    return false;
  }
  const std::uint64_t number = getLE(p, 8);
  const auto timeUs = static_cast<std::int64_t>(getLE(p + 8, 8));
  const std::uint8_t kind = p[16];
  const auto userLen = static_cast<std::size_t>(getLE(p + 18, 2));
  if (count_ == 0) {
    // The first record names the segment's base; only a version-2 file may start past 0.
    if (number != 0 && version_ < 2) {
      fail("record number " + std::to_string(number) + " out of sequence");
      return false;
    }
    base_ = number;
  } else if (number != base_ + count_) {
    fail("record number " + std::to_string(number) + " out of sequence");
    return false;
  }
  if (kind > static_cast<std::uint8_t>(RecordKind::Checkpoint)) {
    fail("unknown record kind " + std::to_string(kind));
    return false;
  }
  if ((count_ == 0) != (kind == static_cast<std::uint8_t>(RecordKind::Header))) {
    fail(count_ == 0 ? "the first record is not the session header" : "a second session header");
    return false;
  }
  if ((count_ == 1 && base_ > 0) != (kind == static_cast<std::uint8_t>(RecordKind::Checkpoint))) {
    fail(kind == static_cast<std::uint8_t>(RecordKind::Checkpoint)
             ? "a checkpoint out of place"
             : "a continuation segment without its checkpoint");
    return false;
  }
  if (kJournalFixedPayloadBytes + userLen > len) {
    fail("user length " + std::to_string(userLen) + " past the record's end");
    return false;
  }
  if (count_ > 0 && timeUs < lastTimeUs_) {
    fail("session time " + std::to_string(timeUs) + " us goes back (previous record at " +
         std::to_string(lastTimeUs_) + " us)");
    return false;
  }
  r.number = number;
  r.timeUs = timeUs;
  r.kind = static_cast<RecordKind>(kind);
  r.flags = p[17];
  r.user.assign(reinterpret_cast<const char*>(p + kJournalFixedPayloadBytes), userLen);
  r.json.assign(reinterpret_cast<const char*>(p + kJournalFixedPayloadBytes + userLen),
                len - kJournalFixedPayloadBytes - userLen);
  lastTimeUs_ = timeUs;
  goodBytes_ += kJournalRecordHeadBytes + len;
  ++count_;
  return true;
}

JournalReadResult readJournal(const std::filesystem::path& path) {
  JournalReader reader(path);
  JournalReadResult res;
  res.formatVersion = reader.formatVersion();
  JournalRecord r;
  while (reader.next(r)) res.records.push_back(std::move(r));
  res.base = reader.base();
  res.goodBytes = reader.goodBytes();
  res.fileBytes = reader.fileBytes();
  res.tailError = reader.tailError();
  res.badRecord = reader.badRecord();
  return res;
}

// ---- writer -------------------------------------------------------------------------------

struct JournalWriter::State {
  mutable std::mutex m;  // fd, next, synced, retiring: appends and the sync thread
  std::mutex syncM;      // one sync at a time (a sync takes the retiring segments)
  int fd = -1;
  std::filesystem::path path;
  std::uint64_t next = 0;
  std::uint64_t synced = 0;  // the last record known durable
  bool anySynced = false;
  bool failed = false;
  bool dirPending = false;    // a segment was created: the directory needs a sync
  std::vector<int> retiring;  // older segments' fds, closed once synced
  std::function<void()> hook;
  std::uint64_t recordsWritten = 0, bytesWritten = 0;

  void writeAll(int f, const std::vector<std::uint8_t>& bytes, const std::filesystem::path& p) {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(f, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        failed = true;
        throw JournalError(errnoText("journal write failed on", p));
      }
      done += static_cast<std::size_t>(n);
    }
  }
  std::uint64_t appendLocked(RecordKind kind, std::int64_t timeUs, const std::string& user,
                             const std::string& json, bool durable) {
    if (failed)
      throw JournalError("journal " + path.string() + " failed earlier; nothing more is recorded");
    JournalRecord r{next, timeUs, kind, static_cast<std::uint8_t>(durable ? kRecordDurable : 0),
                    user, json};
    const std::vector<std::uint8_t> bytes = encodeRecord(r);
    writeAll(fd, bytes, path);
    ++next;
    ++recordsWritten;
    bytesWritten += bytes.size();
    return r.number;
  }
};

namespace {

std::vector<std::uint8_t> preamble(std::uint32_t version) {
  std::vector<std::uint8_t> pre(kJournalMagic, kJournalMagic + 8);
  putU32(pre, version);
  putU32(pre, 0);
  return pre;
}

int createPrivate(const std::filesystem::path& path) {
  // 0600: a journal holds every user's input. O_NOFOLLOW: a planted link is not written through.
  return ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
}

}  // namespace

JournalWriter::JournalWriter() : st_(std::make_unique<State>()) {}

JournalWriter JournalWriter::create(const std::filesystem::path& path, std::int64_t timeUs,
                                    const nlohmann::json& header) {
  JournalWriter w;
  State& s = *w.st_;
  s.path = path;
  s.fd = createPrivate(path);
  if (s.fd < 0) throw JournalError(errnoText("cannot create journal", path));
  s.writeAll(s.fd, preamble(kJournalFirstSegmentVersion), path);
  s.appendLocked(RecordKind::Header, timeUs, "", header.dump(), true);
  s.dirPending = true;
  w.sync();
  return w;
}

JournalWriter JournalWriter::resume(const std::filesystem::path& path, std::uint64_t goodBytes,
                                    std::uint64_t nextNumber) {
  JournalWriter w;
  State& s = *w.st_;
  s.path = path;
  s.next = nextNumber;
  s.fd = ::open(path.c_str(), O_WRONLY | O_NOFOLLOW | O_CLOEXEC);
  if (s.fd < 0) throw JournalError(errnoText("cannot open journal", path));
  if (::ftruncate(s.fd, static_cast<off_t>(goodBytes)) != 0 ||
      ::lseek(s.fd, static_cast<off_t>(goodBytes), SEEK_SET) < 0 || ::fdatasync(s.fd) != 0) {
    throw JournalError(errnoText("cannot truncate journal", path));
  }
  s.synced = nextNumber == 0 ? 0 : nextNumber - 1;
  s.anySynced = nextNumber > 0;
  return w;
}

JournalWriter::JournalWriter(JournalWriter&& o) noexcept = default;
JournalWriter& JournalWriter::operator=(JournalWriter&& o) noexcept {
  if (this != &o) {
    JournalWriter old(std::move(*this));  // closes (and syncs) what this held
    st_ = std::move(o.st_);
  }
  return *this;
}

JournalWriter::~JournalWriter() {
  if (!st_) return;
  for (int f : st_->retiring) {
    if (!st_->failed) ::fdatasync(f);
    ::close(f);
  }
  if (st_->fd < 0) return;
  if (!st_->failed) ::fdatasync(st_->fd);
  if (st_->dirPending && !st_->failed) {
    try {
      syncDirectory(st_->path.parent_path().empty() ? "." : st_->path.parent_path());
    } catch (const JournalError&) {
      // Nothing to report to from a destructor; the records themselves are synced.
    }
  }
  ::close(st_->fd);
}

std::uint64_t JournalWriter::append(RecordKind kind, std::int64_t timeUs, const std::string& user,
                                    const std::string& json, bool durable) {
  std::lock_guard<std::mutex> lock(st_->m);
  return st_->appendLocked(kind, timeUs, user, json, durable);
}

void JournalWriter::rotate(const std::filesystem::path& path, std::int64_t timeUs,
                           const std::string& headerJson, const std::string& checkpointJson) {
  std::lock_guard<std::mutex> lock(st_->m);
  State& s = *st_;
  if (s.failed)
    throw JournalError("journal " + s.path.string() + " failed earlier; nothing more is recorded");
  const int fd = createPrivate(path);
  if (fd < 0) throw JournalError(errnoText("cannot create journal segment", path));
  std::vector<std::uint8_t> bytes = preamble(kJournalFormatVersion);
  const auto h = encodeRecord({s.next, timeUs, RecordKind::Header, kRecordDurable, "", headerJson});
  const auto c = encodeRecord(
      {s.next + 1, timeUs, RecordKind::Checkpoint, kRecordDurable, "", checkpointJson});
  bytes.insert(bytes.end(), h.begin(), h.end());
  bytes.insert(bytes.end(), c.begin(), c.end());
  try {
    s.writeAll(fd, bytes, path);
    s.recordsWritten += 2;
    s.bytesWritten += bytes.size();
  } catch (...) {
    ::close(fd);
    ::unlink(path.c_str());
    throw;
  }
  s.retiring.push_back(s.fd);
  s.fd = fd;
  s.path = path;
  s.next += 2;
  s.dirPending = true;
}

std::uint64_t JournalWriter::sync() {
  State& s = *st_;
  std::lock_guard<std::mutex> one(s.syncM);
  int fd = -1;
  std::uint64_t target = 0;
  std::vector<int> retiring;
  bool dir = false;
  std::filesystem::path path;
  {
    std::lock_guard<std::mutex> lock(s.m);
    if (s.failed)
      throw JournalError("journal " + s.path.string() +
                         " failed earlier; nothing more is recorded");
    if (s.next == 0) return 0;
    target = s.next - 1;
    if (s.anySynced && s.synced >= target && s.retiring.empty() && !s.dirPending) return s.synced;
    fd = s.fd;
    retiring = s.retiring;
    dir = s.dirPending;
    path = s.path;
  }
  if (s.hook) s.hook();
  auto failed = [&](const std::string& what) {
    std::lock_guard<std::mutex> lock(s.m);
    s.failed = true;
    return JournalError(errnoText(what, path));
  };
  // Older segments first: a record of the new one is durable only when everything before it is.
  for (int f : retiring) {
    if (::fdatasync(f) != 0) throw failed("journal sync failed on an older segment of");
  }
  if (::fdatasync(fd) != 0) throw failed("journal sync failed on");
  if (dir) {
    try {
      syncDirectory(path.parent_path().empty() ? "." : path.parent_path());
    } catch (const JournalError&) {
      throw failed("cannot sync the directory of");
    }
  }
  std::lock_guard<std::mutex> lock(s.m);
  for (int f : retiring) {
    ::close(f);
    std::erase(s.retiring, f);
  }
  // A rotation after the snapshot above leaves dirPending for the next sync.
  if (dir && s.path == path) s.dirPending = false;
  if (!s.anySynced || target > s.synced) s.synced = target;
  s.anySynced = true;
  return s.synced;
}

std::uint64_t JournalWriter::syncedThrough() const {
  std::lock_guard<std::mutex> lock(st_->m);
  return st_->synced;
}
std::uint64_t JournalWriter::nextNumber() const {
  std::lock_guard<std::mutex> lock(st_->m);
  return st_->next;
}

std::pair<std::uint64_t, std::uint64_t> JournalWriter::written() const {
  std::lock_guard<std::mutex> lock(st_->m);
  return {st_->recordsWritten, st_->bytesWritten};
}
std::filesystem::path JournalWriter::path() const {
  std::lock_guard<std::mutex> lock(st_->m);
  return st_->path;
}
void JournalWriter::setSyncHookForTest(std::function<void()> hook) {
  std::lock_guard<std::mutex> one(st_->syncM);
  st_->hook = std::move(hook);
}

void syncDirectory(const std::filesystem::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw JournalError(errnoText("cannot open directory", dir));
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) throw JournalError(errnoText("cannot sync directory", dir));
}

void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes) {
  static std::atomic<std::uint64_t> counter{0};
  const std::filesystem::path dir = path.parent_path().empty() ? "." : path.parent_path();
  // A unique name per writer and call: two writers never share a temporary file, and O_EXCL with
  // O_NOFOLLOW refuses anything planted at that name.
  const std::filesystem::path tmp = path.string() + ".tmp." + std::to_string(::getpid()) + "." +
                                    std::to_string(counter.fetch_add(1));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0) throw JournalError(errnoText("cannot create", tmp));
  auto fail = [&](const std::string& what) {
    const JournalError e(errnoText(what, tmp));
    ::close(fd);
    ::unlink(tmp.c_str());
    return e;
  };
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw fail("cannot write");
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) throw fail("cannot sync");
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const JournalError e(errnoText("cannot rename onto", path));
    ::unlink(tmp.c_str());
    throw e;
  }
  syncDirectory(dir);
}

void makePrivateDirectory(const std::filesystem::path& dir, std::ostream& log) {
  if (!std::filesystem::exists(dir)) {
    if (!dir.parent_path().empty() && !std::filesystem::exists(dir.parent_path())) {
      std::filesystem::create_directories(dir.parent_path());
    }
    if (::mkdir(dir.c_str(), 0700) != 0 && errno != EEXIST)
      throw JournalError(errnoText("cannot create", dir));
  }
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0) throw JournalError(errnoText("cannot stat", dir));
  if (!S_ISDIR(st.st_mode)) throw JournalError(dir.string() + " is not a directory");
  if ((st.st_mode & 077) != 0) {
    if (::chmod(dir.c_str(), 0700) != 0)
      throw JournalError(errnoText("cannot restrict the mode of", dir));
    char was[8];
    std::snprintf(was, sizeof was, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    log << "journal: " << dir.string() << " was mode " << was << " (open to others): now 0700\n";
  }
}

}  // namespace lensroom::server
