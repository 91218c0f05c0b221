#pragma once
// The session journal (docs/journal-format.md): append-only files of length-prefixed records,
// each with a CRC-32 (zlib), holding the session time (int64 us), the user and the accepted input
// (its validated JSON text). A journal is a chain of segments: the first (journal.lrj) starts with
// the session header as record 0; each later one starts with the same header, numbered on from
// the segment before, and a checkpoint (the session after the record before it), so a segment is
// readable on its own and older ones can be deleted.
//
// Durability: append() writes every record with write(2) at once (a killed process loses
// nothing written) and does not sync; sync() makes every record written so far durable in one
// fdatasync (group commit) and may run on another thread than append() (server/durable.h runs it
// on a sync thread, off the session lock). A durable record's acknowledgement waits for a sync
// that covers it.
//
// Reading never trusts the file: a short, oversized or checksum-failing record ends the readable
// journal; the reader says which record and why, and keeps everything before it. JournalReader
// reads one record at a time (recovery never holds a whole journal in memory).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace lensroom::server {

inline constexpr char kJournalMagic[8] = {'L', 'R', 'J', 'O', 'U', 'R', 'N', 'L'};
// Version 2 adds continuation segments (a first record numbered > 0). A segment that starts at
// record 0 is still written as version 1, so a journal that never rotated reads on older builds.
inline constexpr std::uint32_t kJournalFormatVersion = 2;
inline constexpr std::uint32_t kJournalFirstSegmentVersion = 1;
inline constexpr std::size_t kJournalPreambleBytes = 16;      // magic, u32 version, u32 reserved
inline constexpr std::size_t kJournalRecordHeadBytes = 8;     // u32 payload length, u32 crc32
inline constexpr std::size_t kJournalFixedPayloadBytes = 20;  // number, time, kind, flags, user len
// A record larger than this is corruption, not data (a header with 10^4 saved poses is ~3 MiB).
inline constexpr std::uint32_t kJournalMaxPayloadBytes = 64u << 20;

// The deepest nesting of arrays and objects a journal or snapshot document may hold: deeper
// documents are refused while parsing, before anything recursive (copy, dump) touches them.
inline constexpr int kJournalMaxJsonDepth = 64;

// Header: the session header (first record of every segment). Checkpoint: second record of a
// continuation segment, the session after the record before the segment (no-op when applied).
enum class RecordKind : std::uint8_t { Header = 0, Input = 1, Restore = 2, Checkpoint = 3 };
inline constexpr std::uint8_t kRecordDurable = 1;  // flags bit 0: fsync'ed before the ack

struct JournalRecord {
  std::uint64_t number = 0;  // consecutive over the segments; a segment's header is its first
  std::int64_t timeUs = 0;   // session time the input was applied at
  RecordKind kind = RecordKind::Input;
  std::uint8_t flags = 0;
  std::string user;  // the actor ("" for header and restore records)
  std::string json;  // header document, validated input, or restore document
};

// Encodes one record (framing included); decodePayload is its inverse for the payload part.
std::vector<std::uint8_t> encodeRecord(const JournalRecord& r);

// Parses a journal or snapshot document, refusing nesting deeper than kJournalMaxJsonDepth
// (nlohmann::json copies and dumps recursively). Throws nlohmann::json::exception or JournalError.
nlohmann::json parseJournalJson(const std::string& text);
nlohmann::json parseJournalJson(std::istream& in);

struct JournalReadResult {
  std::uint32_t formatVersion = 0;
  std::uint64_t base = 0;              // the first record's number (0 for journal.lrj)
  std::vector<JournalRecord> records;  // every readable record, in order
  std::uint64_t goodBytes = 0;         // file offset just after the last readable record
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

// Reads a journal segment one record at a time. The constructor throws JournalError when the file
// cannot be opened, is not a journal, or has a newer format version; a torn or corrupt tail is not
// an exception: next() returns false and tailError says why.
class JournalReader {
 public:
  explicit JournalReader(const std::filesystem::path& path);
  // The next readable record; false at the end of the file or at the first bad record.
  bool next(JournalRecord& out);
  std::uint32_t formatVersion() const { return version_; }
  std::uint64_t base() const { return base_; }  // valid after the first next()
  std::uint64_t recordsRead() const { return count_; }
  std::uint64_t goodBytes() const { return goodBytes_; }
  std::uint64_t fileBytes() const { return fileBytes_; }
  const std::optional<std::string>& tailError() const { return tailError_; }
  const std::optional<std::uint64_t>& badRecord() const { return badRecord_; }

 private:
  void fail(const std::string& why);
  std::filesystem::path path_;
  std::ifstream in_;
  std::vector<std::uint8_t> buf_;
  std::uint32_t version_ = 0;
  std::uint64_t base_ = 0, count_ = 0, goodBytes_ = 0, fileBytes_ = 0;
  std::int64_t lastTimeUs_ = 0;
  bool done_ = false;
  std::optional<std::string> tailError_;
  std::optional<std::uint64_t> badRecord_;
};

// Reads a whole segment into memory (tests and replay; recovery streams with JournalReader).
JournalReadResult readJournal(const std::filesystem::path& path);

class JournalWriter {
 public:
  // Creates a new journal (fails if the file exists) with its preamble and header record, synced
  // (file and directory) before returning.
  static JournalWriter create(const std::filesystem::path& path, std::int64_t timeUs,
                              const nlohmann::json& header);
  // Opens an existing segment for appending after `goodBytes` (the file is truncated there, a
  // torn tail having been read and reported first), the next record being `nextNumber`.
  static JournalWriter resume(const std::filesystem::path& path, std::uint64_t goodBytes,
                              std::uint64_t nextNumber);
  JournalWriter(JournalWriter&&) noexcept;
  JournalWriter& operator=(JournalWriter&&) noexcept;
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  ~JournalWriter();  // syncs what is unsynced (a clean close loses nothing)

  // Appends a record (its number is assigned here and returned) with write(2); no sync. Throws
  // JournalError when the write fails; after a failure every later append and sync fails too (the
  // file may hold a partial record, so nothing may follow it).
  std::uint64_t append(RecordKind kind, std::int64_t timeUs, const std::string& user,
                       const std::string& json, bool durable);
  // Starts a new segment at `path` (created 0600, never over an existing file): its header record
  // `headerJson` and a checkpoint record `checkpointJson`, numbered on. Appends go there from now
  // on; the segment before stays open until the next sync() has synced it (and the directory).
  void rotate(const std::filesystem::path& path, std::int64_t timeUs, const std::string& headerJson,
              const std::string& checkpointJson);
  // Makes every record appended before the call durable (one fdatasync per open segment, plus the
  // directory after a rotation) and returns the number of the last durable record. Safe to call
  // from one thread while another appends; concurrent syncs are serialised.
  std::uint64_t sync();
  std::uint64_t syncedThrough() const;  // the last record known durable
  std::uint64_t nextNumber() const;
  // Records and bytes this writer wrote (segment headers included), for the server's metrics.
  std::pair<std::uint64_t, std::uint64_t> written() const;
  std::filesystem::path path() const;  // the segment appended to
  // Tests only: runs on the syncing thread before each fdatasync (e.g. to make a sync slow).
  void setSyncHookForTest(std::function<void()> hook);

 private:
  struct State;
  JournalWriter();
  std::unique_ptr<State> st_;
};

// fsync of a directory (after creating or renaming a file in it).
void syncDirectory(const std::filesystem::path& dir);
// Writes `bytes` to `path` atomically: a temporary file in the same directory (a unique name,
// created 0600 with O_EXCL|O_NOFOLLOW: a planted file or link is never written through), fsync,
// rename over `path`, fsync the directory. A crash leaves either the old file or the new one.
void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes);
// Creates `dir` (and its parents) with mode 0700; an existing one open to group or others is
// tightened to 0700, saying so on `log`. A journal holds every user's input.
void makePrivateDirectory(const std::filesystem::path& dir, std::ostream& log);

}  // namespace lensroom::server
