#include "server/journal.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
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

std::int64_t wallUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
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

JournalReadResult readJournal(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw JournalError("cannot open journal " + path.string());
  std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  JournalReadResult res;
  res.fileBytes = data.size();
  if (data.size() < kJournalPreambleBytes || std::memcmp(data.data(), kJournalMagic, 8) != 0) {
    throw JournalError(path.string() + ": not a Lensroom journal (no LRJOURNL preamble)");
  }
  res.formatVersion = static_cast<std::uint32_t>(getLE(data.data() + 8, 4));
  if (res.formatVersion > kJournalFormatVersion || res.formatVersion == 0) {
    throw JournalError(path.string() + ": journal format version " + std::to_string(res.formatVersion) +
                       " (this build reads version " + std::to_string(kJournalFormatVersion) + ")");
  }
  std::size_t off = kJournalPreambleBytes;
  res.goodBytes = off;
  std::uint64_t n = 0;
  auto fail = [&](const std::string& why) {
    res.badRecord = n;
    res.tailError = "record " + std::to_string(n) + " at byte " + std::to_string(off) + ": " + why;
  };
  while (off < data.size()) {
    if (data.size() - off < kJournalRecordHeadBytes) {
      fail("torn record head (" + std::to_string(data.size() - off) + " of " +
           std::to_string(kJournalRecordHeadBytes) + " bytes)");
      break;
    }
    const auto len = static_cast<std::uint32_t>(getLE(data.data() + off, 4));
    const auto crc = static_cast<std::uint32_t>(getLE(data.data() + off + 4, 4));
    if (len > kJournalMaxPayloadBytes || len < kJournalFixedPayloadBytes) {
      fail("impossible payload length " + std::to_string(len));
      break;
    }
    if (data.size() - off - kJournalRecordHeadBytes < len) {
      fail("torn record (" + std::to_string(data.size() - off - kJournalRecordHeadBytes) + " of " +
           std::to_string(len) + " payload bytes)");
      break;
    }
    const std::uint8_t* p = data.data() + off + kJournalRecordHeadBytes;
    const std::uint32_t actual = crcOf(p, len);
    if (actual != crc) {
      fail("checksum mismatch (stored " + hex32(crc) + ", computed " + hex32(actual) + ")");
      break;
    }
    JournalRecord r;
    r.number = getLE(p, 8);
    r.timeUs = static_cast<std::int64_t>(getLE(p + 8, 8));
    const std::uint8_t kind = p[16];
    r.flags = p[17];
    const auto userLen = static_cast<std::size_t>(getLE(p + 18, 2));
    if (r.number != n) {
      fail("record number " + std::to_string(r.number) + " out of sequence");
      break;
    }
    if (kind > static_cast<std::uint8_t>(RecordKind::Restore)) {
      fail("unknown record kind " + std::to_string(kind));
      break;
    }
    if ((n == 0) != (kind == static_cast<std::uint8_t>(RecordKind::Header))) {
      fail(n == 0 ? "the first record is not the session header" : "a second session header");
      break;
    }
    if (kJournalFixedPayloadBytes + userLen > len) {
      fail("user length " + std::to_string(userLen) + " past the record's end");
      break;
    }
    if (!res.records.empty() && r.timeUs < res.records.back().timeUs) {
      fail("session time " + std::to_string(r.timeUs) + " us goes back (previous record at " +
           std::to_string(res.records.back().timeUs) + " us)");
      break;
    }
    r.kind = static_cast<RecordKind>(kind);
    r.user.assign(reinterpret_cast<const char*>(p + kJournalFixedPayloadBytes), userLen);
    r.json.assign(reinterpret_cast<const char*>(p + kJournalFixedPayloadBytes + userLen),
                  len - kJournalFixedPayloadBytes - userLen);
    res.records.push_back(std::move(r));
    off += kJournalRecordHeadBytes + len;
    res.goodBytes = off;
    ++n;
  }
  return res;
}

// ---- writer -------------------------------------------------------------------------------

JournalWriter JournalWriter::create(const std::filesystem::path& path, std::int64_t timeUs,
                                    const nlohmann::json& header) {
  JournalWriter w;
  w.path_ = path;
  w.fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (w.fd_ < 0) throw JournalError(errnoText("cannot create journal", path));
  std::vector<std::uint8_t> pre(kJournalMagic, kJournalMagic + 8);
  putU32(pre, kJournalFormatVersion);
  putU32(pre, 0);
  w.writeAll(pre);
  w.append(RecordKind::Header, timeUs, "", header.dump(), true);
  syncDirectory(path.parent_path().empty() ? "." : path.parent_path());
  return w;
}

JournalWriter JournalWriter::resume(const std::filesystem::path& path, std::uint64_t goodBytes,
                                    std::uint64_t nextNumber) {
  JournalWriter w;
  w.path_ = path;
  w.next_ = nextNumber;
  w.fd_ = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (w.fd_ < 0) throw JournalError(errnoText("cannot open journal", path));
  if (::ftruncate(w.fd_, static_cast<off_t>(goodBytes)) != 0 ||
      ::lseek(w.fd_, static_cast<off_t>(goodBytes), SEEK_SET) < 0 || ::fdatasync(w.fd_) != 0) {
    throw JournalError(errnoText("cannot truncate journal", path));
  }
  w.lastSyncWallUs_ = wallUs();
  return w;
}

JournalWriter::JournalWriter(JournalWriter&& o) noexcept { *this = std::move(o); }
JournalWriter& JournalWriter::operator=(JournalWriter&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.fd_;
    o.fd_ = -1;
    path_ = std::move(o.path_);
    next_ = o.next_;
    failed_ = o.failed_;
    unsynced_ = o.unsynced_;
    lastSyncWallUs_ = o.lastSyncWallUs_;
    batchSyncUs = o.batchSyncUs;
  }
  return *this;
}

JournalWriter::~JournalWriter() {
  if (fd_ < 0) return;
  if (unsynced_ && !failed_) ::fdatasync(fd_);
  ::close(fd_);
}

void JournalWriter::writeAll(const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      failed_ = true;
      throw JournalError(errnoText("journal write failed on", path_));
    }
    done += static_cast<std::size_t>(n);
  }
}

std::uint64_t JournalWriter::append(RecordKind kind, std::int64_t timeUs, const std::string& user,
                                    const std::string& json, bool durable) {
  if (failed_) throw JournalError("journal " + path_.string() + " failed earlier; nothing more is recorded");
  JournalRecord r{next_, timeUs, kind, static_cast<std::uint8_t>(durable ? kRecordDurable : 0), user, json};
  const auto bytes = encodeRecord(r);
  writeAll(bytes);
  ++next_;
  unsynced_ = true;
  if (durable || wallUs() - lastSyncWallUs_ >= batchSyncUs) sync();
  return r.number;
}

void JournalWriter::sync() {
  if (failed_) throw JournalError("journal " + path_.string() + " failed earlier; nothing more is recorded");
  if (::fdatasync(fd_) != 0) {
    failed_ = true;
    throw JournalError(errnoText("journal sync failed on", path_));
  }
  unsynced_ = false;
  lastSyncWallUs_ = wallUs();
}

void syncDirectory(const std::filesystem::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw JournalError(errnoText("cannot open directory", dir));
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) throw JournalError(errnoText("cannot sync directory", dir));
}

void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes) {
  const std::filesystem::path dir = path.parent_path().empty() ? "." : path.parent_path();
  const std::filesystem::path tmp = path.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw JournalError(errnoText("cannot create", tmp));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ::close(fd);
      throw JournalError(errnoText("cannot write", tmp));
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    ::close(fd);
    throw JournalError(errnoText("cannot sync", tmp));
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) throw JournalError(errnoText("cannot rename onto", path));
  syncDirectory(dir);
}

}  // namespace lensroom::server
