#pragma once
// DICOMweb (PS3.18) against a PACS: a series retrieved for loadVolume (QIDO-RS to find it, WADO-RS
// to fetch it, decoded by the disk DICOM loader in its child process), and an instance stored back
// (STOW-RS). Over libcurl, one easy handle per call; no redirect is followed (credentials stay with
// the host they were given for). docs/dicomweb.md lists the URL forms, requests and errors.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "renderer/core/io/load.h"

namespace lensroom {

// A DICOMweb error that is not a load's (a store); loads throw LoadError as every loader does.
class DicomwebError : public LoadError {
 public:
  using LoadError::LoadError;
};

// dicomweb://HOST[:PORT]/BASE[/studies/STUDY_UID[/series/SERIES_UID]] (dicomwebs://: https).
struct DicomwebUrl {
  bool tls = false;
  std::string host;       // as written (lower case); an IPv6 literal keeps its brackets
  int port = 0;           // 0: the scheme's (80, 443)
  std::string base;       // the path before /studies, without a trailing '/': "" or "/dicom-web"
  std::string studyUid;   // empty when the URL stops before /studies
  std::string seriesUid;  // empty when the URL names a study only
  // "http://HOST[:PORT]BASE", what every request starts with.
  std::string httpBase() const;
  // "HOST[:PORT]", for messages.
  std::string hostPort() const;
};

// True for a path that starts with dicomweb:// or dicomwebs:// (case-insensitive scheme).
bool isDicomwebUrl(const std::string& url);

// Parses `url`; a URL that names a study must carry a study UID and may carry a series UID, UIDs
// being digits and dots (at most 64). Refused, as LoadError naming the URL (its userinfo left
// out): another scheme, userinfo (user:password@: credentials belong in the configuration), a
// query or fragment, an empty host, a bad port, anything after the series UID.
DicomwebUrl parseDicomwebUrl(const std::string& url);

// Stores one DICOM Part-10 object in `studyUid` at the server of `baseUrl`
// (dicomweb[s]://HOST[:PORT]/BASE; a URL naming a study or series is cut to its BASE): STOW-RS
// POST BASE/studies/STUDY_UID with one application/dicom part. Succeeds on HTTP 2xx whose JSON
// answer has no item in FailedSOPSequence (0008,1198) and one in ReferencedSOPSequence
// (0008,1199); returns that item's ReferencedSOPInstanceUID. Else throws DicomwebError naming the
// URL, the HTTP status and the failure reason the server gave.
std::string dicomwebStore(const std::string& baseUrl, const std::string& studyUid,
                          const std::vector<std::uint8_t>& dicom,
                          const std::vector<DicomwebCredential>& credentials,
                          std::chrono::milliseconds connectTimeout = std::chrono::seconds(10),
                          std::chrono::milliseconds timeout = std::chrono::seconds(120));

namespace io {

// loadVolume for dicomweb:// URLs: the study's series listed (QIDO-RS), one chosen (the URL's,
// else options.seriesUid / seriesIndex, else the first, said in notes), retrieved (WADO-RS) into a
// private temporary directory and loaded from it by loadDicom. LoadedVolume::series lists the
// study's series as the PACS does, in SeriesInstanceUID order (the disk loader's order).
LoadedVolume loadDicomweb(const std::string& url, const LoadOptions& options);

// A multipart/related body read as it arrives, in pieces of any size (RFC 2046: a delimiter is
// CRLF "--" boundary; a bare LF is accepted too; the first may start the body). Each part's
// headers are checked by `onHeaders` (lower-cased names and their values; throw to refuse) and
// its bytes go to `onData`; `onEnd` closes a part. Throws LoadError (via the callbacks' own or
// "corrupt multipart body: ...") on malformed input.
class MultipartReader {
 public:
  struct Callbacks {
    std::function<void(std::size_t part, const std::vector<std::pair<std::string, std::string>>&)>
        onHeaders;
    std::function<void(const char* data, std::size_t n)> onData;
    std::function<void()> onEnd;
  };
  MultipartReader(std::string boundary, Callbacks callbacks);
  void feed(const char* data, std::size_t n);
  // After the last piece: true when the closing delimiter was seen.
  bool complete() const { return state_ == State::Done; }
  std::size_t parts() const { return parts_; }

  // The boundary parameter of a Content-Type ("multipart/related; type=...; boundary="a b""),
  // unquoted; "" when the type is not multipart/related or has no boundary.
  static std::string boundaryOf(const std::string& contentType);

 private:
  enum class State { Preamble, AfterDelimiter, Headers, Data, Done };
  void headersDone();
  std::string delimiter_;  // "\n--" + boundary
  Callbacks cb_;
  State state_ = State::Preamble;
  std::string buf_;
  std::size_t parts_ = 0;
  std::vector<std::pair<std::string, std::string>> headers_;
};

// Writes a directory of retrieved instances: mkdtemp under the temporary directory, mode 0700,
// removed with everything in it when the object goes (an exception included).
class PrivateTempDir {
 public:
  explicit PrivateTempDir(const std::string& prefix);
  ~PrivateTempDir();
  PrivateTempDir(const PrivateTempDir&) = delete;
  PrivateTempDir& operator=(const PrivateTempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace io
}  // namespace lensroom
