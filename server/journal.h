#pragma once
// The session journal (docs/journal-format.md): an append-only file of length-prefixed records,
// each with a CRC-32 (zlib), holding the session time (int64 us), the user and the accepted input
// (its validated JSON text). Record 0 is the session header (scene, users, render settings); the
// others are inputs, in the order they were applied, and restore markers (a server restart).
//
// Durability: append() writes every record with write(2) at once (a killed process loses
// nothing written); a record marked durable is fdatasync'ed before append() returns, so its
// acknowledgement is never sent before it is on disk. Other records (poses, camera drags) reach
// the disk with the next durable record, or within `batchSyncUs` of wall time at the next append.
//
// Reading never trusts the file: a short, oversized or checksum-failing record ends the readable
// journal; readJournal() says which record and why, and keeps everything before it.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace lensroom::server {

inline constexpr char kJournalMagic[8] = {'L', 'R', 'J', 'O', 'U', 'R', 'N', 'L'};
inline constexpr std::uint32_t kJournalFormatVersion = 1;
inline constexpr std::size_t kJournalPreambleBytes = 16;   // magic, u32 version, u32 reserved
inline constexpr std::size_t kJournalRecordHeadBytes = 8;  // u32 payload length, u32 crc32
inline constexpr std::size_t kJournalFixedPayloadBytes = 20;  // number, time, kind, flags, user len
// A record larger than this is corruption, not data (a header with 10^4 saved poses is ~3 MiB).
inline constexpr std::uint32_t kJournalMaxPayloadBytes = 64u << 20;

enum class RecordKind : std::uint8_t { Header = 0, Input = 1, Restore = 2 };
inline constexpr std::uint8_t kRecordDurable = 1;  // flags bit 0: fsync'ed before the ack

struct JournalRecord {
  std::uint64_t number = 0;   // 0 = the header; consecutive
  std::int64_t timeUs = 0;    // session time the input was applied at
  RecordKind kind = RecordKind::Input;
  std::uint8_t flags = 0;
  std::string user;           // the actor ("" for header and restore records)
  std::string json;           // header document, validated input, or restore document
};

// Encodes one record (framing included); decodePayload is its inverse for the payload part.
std::vector<std::uint8_t> encodeRecord(const JournalRecord& r);

struct JournalReadResult {
  std::uint32_t formatVersion = 0;
  std::vector<JournalRecord> records;   // every readable record, in order
  std::uint64_t goodBytes = 0;          // file offset just after the last readable record
  std::uint64_t fileBytes = 0;
  // Set when the file does not end cleanly after the last record (torn or corrupt tail): the
  // record number that could not be read and why, e.g. "record 12 at byte 3301: checksum
  // mismatch (stored 0x1a2b3c4d, computed 0x99aa00ff)".
  std::optional<std::string> tailError;
  std::optional<std::uint64_t> badRecord;
};

class JournalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads a journal. Throws JournalError when the file cannot be opened, is not a journal, or has a
// newer format version; a torn or corrupt tail is not an exception (see tailError).
JournalReadResult readJournal(const std::filesystem::path& path);

class JournalWriter {
 public:
  // Creates a new journal (fails if the file exists) with its preamble and header record, synced
  // (file and directory) before returning.
  static JournalWriter create(const std::filesystem::path& path, std::int64_t timeUs,
                              const nlohmann::json& header);
  // Opens an existing journal for appending after `goodBytes` (the file is truncated there, a
  // torn tail having been read and reported first), the next record being `nextNumber`.
  static JournalWriter resume(const std::filesystem::path& path, std::uint64_t goodBytes,
                              std::uint64_t nextNumber);
  JournalWriter(JournalWriter&&) noexcept;
  JournalWriter& operator=(JournalWriter&&) noexcept;
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  ~JournalWriter();

  // Appends a record (its number is assigned here and returned). Throws JournalError when the
  // write or the sync fails; after a failure every later append fails too (the file may hold a
  // partial record, so nothing may follow it).
  std::uint64_t append(RecordKind kind, std::int64_t timeUs, const std::string& user,
                       const std::string& json, bool durable);
  void sync();  // fdatasync now (shutdown, before a snapshot)
  std::uint64_t nextNumber() const { return next_; }
  const std::filesystem::path& path() const { return path_; }
  std::int64_t batchSyncUs = 1'000'000;  // wall time a batched record may wait for its sync

 private:
  JournalWriter() = default;
  void writeAll(const std::vector<std::uint8_t>& bytes);
  int fd_ = -1;
  std::filesystem::path path_;
  std::uint64_t next_ = 0;
  bool failed_ = false;
  bool unsynced_ = false;
  std::int64_t lastSyncWallUs_ = 0;
};

// fsync of a directory (after creating or renaming a file in it).
void syncDirectory(const std::filesystem::path& dir);
// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename over
// `path`, fsync the directory. A crash leaves either the old file or the new one, never a mix.
void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes);

}  // namespace lensroom::server
