// DICOMweb through libcurl: QIDO-RS lists a study's series, WADO-RS retrieves one into a private
// temporary directory (the multipart body parsed as it arrives, refused once it passes the memory
// budget), and the disk DICOM loader decodes that directory in its child process; STOW-RS stores
// an instance back. Credentials come from LoadOptions by URL prefix and never from the URL, and
// no message names them.
#include "renderer/core/io/dicomweb.h"

#include <fcntl.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <curl/curl.h>
#include <fmt/core.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <exception>
#include <mutex>
#include <optional>
#include <random>
#include <string_view>

#include <nlohmann/json.hpp>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace lensroom {

namespace {

constexpr double kMiB = 1024.0 * 1024.0;
// A QIDO-RS or STOW-RS answer is a small JSON document: more than this is refused.
constexpr std::size_t kMaxJsonBytes = std::size_t{16} << 20;
// Part headers are a few short lines; a body that never ends them is refused.
constexpr std::size_t kMaxPartHeaderBytes = 16 << 10;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trimmed(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() &&
         (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n'))
    s.remove_suffix(1);
  return std::string(s);
}

bool startsWithNoCase(const std::string& s, std::string_view prefix) {
  return s.size() >= prefix.size() && lower(s.substr(0, prefix.size())) == prefix;
}

bool isUid(const std::string& s) {
  if (s.empty() || s.size() > 64 || s.front() == '.' || s.back() == '.') return false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c == '.' ? (s[i - 1] == '.') : !std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

bool isPathSegment(const std::string& s) {
  if (s.empty() || s == "." || s == "..") return false;
  return std::all_of(s.begin(), s.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~';
  });
}

// Scheme, authority and path of a URL, for both the dataset URLs and the credentials' prefixes.
struct UrlParts {
  bool tls = false;
  std::string host;
  int port = 0;
  std::string path;     // from the first '/' on, "" when there is none
  std::string display;  // the URL without userinfo
  std::string error;    // why it is not a usable URL; "" when it is
};

UrlParts splitUrl(const std::string& url, bool allowHttp) {
  UrlParts u;
  std::size_t at = 0;
  if (startsWithNoCase(url, "dicomweb://"))
    at = 11;
  else if (startsWithNoCase(url, "dicomwebs://"))
    at = 12, u.tls = true;
  else if (allowHttp && startsWithNoCase(url, "http://"))
    at = 7;
  else if (allowHttp && startsWithNoCase(url, "https://"))
    at = 8, u.tls = true;
  else {
    u.display = url;
    u.error = allowHttp ? "not a dicomweb://, dicomwebs://, http:// or https:// URL"
                        : "not a dicomweb:// or dicomwebs:// URL";
    return u;
  }
  const std::size_t end = url.find_first_of("/?#", at);
  std::string authority = url.substr(at, end == std::string::npos ? std::string::npos : end - at);
  const std::string rest = end == std::string::npos ? std::string() : url.substr(end);
  const std::size_t userinfo = authority.rfind('@');
  u.display = url.substr(0, at) +
              (userinfo == std::string::npos ? authority : authority.substr(userinfo + 1)) + rest;
  if (userinfo != std::string::npos) {
    u.error =
        "the URL carries credentials (user:password@HOST); put them in the DICOMweb credentials "
        "of the configuration instead";
    return u;
  }
  std::string portText;
  if (!authority.empty() && authority.front() == '[') {
    const std::size_t close = authority.find(']');
    if (close == std::string::npos) return (u.error = "unterminated IPv6 address"), u;
    u.host = authority.substr(0, close + 1);
    const std::string after = authority.substr(close + 1);
    if (!after.empty()) {
      if (after.front() != ':') return (u.error = "unexpected text after the IPv6 address"), u;
      portText = after.substr(1);
    }
    const bool ok = std::all_of(u.host.begin() + 1, u.host.end() - 1, [](unsigned char c) {
      return std::isxdigit(c) || c == ':' || c == '.';
    });
    if (!ok || u.host.size() < 3) return (u.error = "malformed IPv6 address"), u;
  } else {
    const std::size_t colon = authority.find(':');
    u.host = authority.substr(0, colon);
    if (colon != std::string::npos) portText = authority.substr(colon + 1);
    if (u.host.empty()) return (u.error = "no host"), u;
    const bool ok = std::all_of(u.host.begin(), u.host.end(), [](unsigned char c) {
      return std::isalnum(c) || c == '-' || c == '.' || c == '_';
    });
    if (!ok) return (u.error = "the host holds characters a host name cannot"), u;
  }
  u.host = lower(u.host);
  if (!portText.empty() || (authority.find(':') != std::string::npos && u.host.front() != '[')) {
    const bool digits = !portText.empty() && portText.size() <= 5 &&
                        std::all_of(portText.begin(), portText.end(),
                                    [](unsigned char c) { return std::isdigit(c); });
    const int port = digits ? std::stoi(portText) : 0;
    if (port < 1 || port > 65535) return (u.error = "the port is not a number from 1 to 65535"), u;
    u.port = port;
  }
  if (rest.find_first_of("?#") != std::string::npos)
    return (u.error = "a query or fragment (?, #) is not part of a DICOMweb dataset URL"), u;
  u.path = rest;
  return u;
}

int effectivePort(bool tls, int port) {
  return port ? port : (tls ? 443 : 80);
}

// Which credential applies to a request: same scheme, host and port, path under the prefix's.
const DicomwebCredential* credentialFor(const std::vector<DicomwebCredential>& credentials,
                                        bool tls, const std::string& host, int port,
                                        const std::string& path) {
  const DicomwebCredential* best = nullptr;
  std::size_t bestLength = 0;
  for (std::size_t i = 0; i < credentials.size(); ++i) {
    const UrlParts p = splitUrl(credentials[i].urlPrefix, true);
    // The prefix itself is never shown: it might hold what it should not (userinfo).
    if (!p.error.empty())
      throw LoadError(fmt::format("DICOMweb credential {}: its URL prefix is not usable: {}", i,
                                  p.error.starts_with("the URL carries credentials")
                                      ? "it carries user:password@; give them as user and password"
                                      : p.error));
    if (p.tls != tls || p.host != host || effectivePort(p.tls, p.port) != effectivePort(tls, port))
      continue;
    std::string prefixPath = p.path;
    while (!prefixPath.empty() && prefixPath.back() == '/') prefixPath.pop_back();
    const bool under = prefixPath.empty() || path == prefixPath ||
                       (path.starts_with(prefixPath) && path[prefixPath.size()] == '/');
    if (!under) continue;
    if (!best || prefixPath.size() + 1 > bestLength) {
      best = &credentials[i];
      bestLength = prefixPath.size() + 1;
    }
  }
  return best;
}

void curlGlobalInit() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

// "N bytes" under a MiB, "N.N MiB" from there on.
std::string sizeText(std::uint64_t bytes) {
  return bytes < (1u << 20) ? fmt::format("{} bytes", bytes)
                            : fmt::format("{:.1f} MiB", static_cast<double>(bytes) / kMiB);
}

std::string seconds(std::chrono::milliseconds ms) {
  return fmt::format("{:g} s", static_cast<double>(ms.count()) / 1000.0);
}

// One HTTP request's input and what came back. A 2xx body goes to `onBody` when it is set (and is
// collected into `body` otherwise, as every other status's body is, up to kMaxJsonBytes).
struct Transfer {
  std::string url;
  const char* what = "";  // "QIDO-RS", "WADO-RS", "STOW-RS": which request, in messages
  std::vector<std::string> headers;
  const std::string* postBody = nullptr;
  std::function<void(const char*, std::size_t)> onBody;
  std::function<void(std::uint64_t contentLength)> onContentLength;  // 2xx answers; may throw

  long status = 0;
  std::string contentType;
  std::string body;
  std::uint64_t received = 0;
  bool connected = false;    // a connection (new or reused) was ready for the request
  std::exception_ptr error;  // thrown by a callback, rethrown after curl returns
};

// A libcurl easy handle for one dataset or store: requests to one server, its connection reused.
class Session {
 public:
  Session(std::string display, std::string hostPort, const DicomwebCredential* credential,
          std::chrono::milliseconds connectTimeout, std::chrono::milliseconds timeout)
      : display_(std::move(display)),
        hostPort_(std::move(hostPort)),
        connectTimeout_(connectTimeout),
        timeout_(timeout) {
    curlGlobalInit();
    h_ = curl_easy_init();
    if (!h_) fail("cannot start an HTTP client (curl_easy_init failed)");
    curl_easy_setopt(h_, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(h_, CURLOPT_PROTOCOLS_STR, "http,https");
    curl_easy_setopt(h_, CURLOPT_FOLLOWLOCATION, 0L);
    curl_easy_setopt(h_, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(connectTimeout.count()));
    curl_easy_setopt(h_, CURLOPT_TIMEOUT_MS, static_cast<long>(timeout.count()));
    curl_easy_setopt(h_, CURLOPT_ERRORBUFFER, errors_.data());
    curl_easy_setopt(h_, CURLOPT_USERAGENT, "lensroom");
    if (credential && !credential->user.empty()) {
      curl_easy_setopt(h_, CURLOPT_HTTPAUTH, static_cast<long>(CURLAUTH_BASIC));
      curl_easy_setopt(h_, CURLOPT_USERNAME, credential->user.c_str());
      curl_easy_setopt(h_, CURLOPT_PASSWORD, credential->password.c_str());
    } else if (credential && !credential->bearerToken.empty()) {
      curl_easy_setopt(h_, CURLOPT_HTTPAUTH, static_cast<long>(CURLAUTH_BEARER));
      curl_easy_setopt(h_, CURLOPT_XOAUTH2_BEARER, credential->bearerToken.c_str());
    }
    curl_easy_setopt(h_, CURLOPT_HEADERFUNCTION, &Session::onHeader);
    curl_easy_setopt(h_, CURLOPT_WRITEFUNCTION, &Session::onWrite);
    curl_easy_setopt(h_, CURLOPT_PREREQFUNCTION, &Session::onConnected);
  }
  ~Session() { curl_easy_cleanup(h_); }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  [[noreturn]] void fail(const std::string& what) const { io::fail(display_, what); }
  const std::string& hostPort() const { return hostPort_; }

  // Runs the request; transport failures, timeouts and 401/403 throw, every other status returns.
  void perform(Transfer& t) {
    errors_[0] = '\0';
    curl_slist* headers = nullptr;
    for (const std::string& line : t.headers) headers = curl_slist_append(headers, line.c_str());
    struct Freer {
      curl_slist* l;
      ~Freer() { curl_slist_free_all(l); }
    } freer{headers};
    curl_easy_setopt(h_, CURLOPT_URL, t.url.c_str());
    curl_easy_setopt(h_, CURLOPT_HTTPHEADER, headers);
    curl_easy_setopt(h_, CURLOPT_HEADERDATA, &t);
    curl_easy_setopt(h_, CURLOPT_WRITEDATA, &t);
    curl_easy_setopt(h_, CURLOPT_PREREQDATA, &t);
    if (t.postBody) {
      curl_easy_setopt(h_, CURLOPT_POST, 1L);
      curl_easy_setopt(h_, CURLOPT_POSTFIELDS, t.postBody->data());
      curl_easy_setopt(h_, CURLOPT_POSTFIELDSIZE_LARGE,
                       static_cast<curl_off_t>(t.postBody->size()));
    } else {
      curl_easy_setopt(h_, CURLOPT_HTTPGET, 1L);
    }
    const CURLcode rc = curl_easy_perform(h_);
    if (t.error) {
      // A callback's refusal (a bare message): named after the dataset here.
      try {
        std::rethrow_exception(t.error);
      } catch (const std::exception& e) {
        fail(e.what());
      }
    }
    curl_easy_getinfo(h_, CURLINFO_RESPONSE_CODE, &t.status);
    if (rc != CURLE_OK) transportFailure(rc, t);
    if (t.status == 401 || t.status == 403)
      fail(fmt::format("{} refused the request (HTTP {}): check the DICOMweb credentials",
                       hostPort_, t.status));
  }

 private:
  [[noreturn]] void transportFailure(CURLcode rc, const Transfer& t) const {
    const std::string detail = errors_[0] ? std::string(errors_.data()) : curl_easy_strerror(rc);
    switch (rc) {
      case CURLE_COULDNT_RESOLVE_HOST:
        fail(fmt::format("cannot resolve the host of {} ({})", hostPort_, detail));
      case CURLE_COULDNT_CONNECT:
        fail(
            fmt::format("cannot connect to {}: connection refused or unreachable (is the "
                        "DICOMweb server running there?) ({})",
                        hostPort_, detail));
      case CURLE_OPERATION_TIMEDOUT:
        if (!t.connected)
          fail(fmt::format("no connection to {} within {} (the DICOMweb connect timeout)",
                           hostPort_, seconds(std::min(connectTimeout_, timeout_))));
        fail(fmt::format(
            "{} did not finish answering the {} request within {} (the DICOMweb timeout; {} "
            "bytes received); nothing was loaded",
            hostPort_, t.what, seconds(timeout_), t.received));
      case CURLE_SSL_CONNECT_ERROR:
      case CURLE_PEER_FAILED_VERIFICATION:
      case CURLE_SSL_CACERT_BADFILE:
      case CURLE_SSL_CERTPROBLEM:
        fail(fmt::format("TLS with {} failed: {}", hostPort_, detail));
      case CURLE_GOT_NOTHING:
      case CURLE_RECV_ERROR:
      case CURLE_SEND_ERROR:
      case CURLE_PARTIAL_FILE:
        fail(fmt::format("the connection to {} broke during the {} request after {} bytes: {}",
                         hostPort_, t.what, t.received, detail));
      default:
        fail(fmt::format("the {} request to {} failed: {}", t.what, hostPort_, detail));
    }
  }

  static std::size_t onHeader(char* data, std::size_t size, std::size_t count, void* user) {
    auto& t = *static_cast<Transfer*>(user);
    const std::size_t n = size * count;
    try {
      const std::string line(data, n);
      if (line.starts_with("HTTP/")) {  // a new response (after 100 Continue, say)
        t.contentType.clear();
        const std::size_t space = line.find(' ');
        t.status = space == std::string::npos ? 0 : std::strtol(line.c_str() + space, nullptr, 10);
        return n;
      }
      const std::size_t colon = line.find(':');
      if (colon == std::string::npos) return n;
      const std::string name = lower(trimmed(line.substr(0, colon)));
      const std::string value = trimmed(line.substr(colon + 1));
      if (name == "content-type") t.contentType = value;
      const bool digits =
          !value.empty() && value.size() < 20 &&
          std::all_of(value.begin(), value.end(), [](unsigned char c) { return std::isdigit(c); });
      if (name == "content-length" && digits && t.onContentLength && t.status / 100 == 2)
        t.onContentLength(std::stoull(value));
    } catch (...) {
      t.error = std::current_exception();
      return 0;
    }
    return n;
  }

  static int onConnected(void* user, char*, char*, int, int) {
    static_cast<Transfer*>(user)->connected = true;
    return CURL_PREREQFUNC_OK;
  }

  static std::size_t onWrite(char* data, std::size_t size, std::size_t count, void* user) {
    auto& t = *static_cast<Transfer*>(user);
    const std::size_t n = size * count;
    try {
      t.received += n;
      if (t.onBody && t.status / 100 == 2) {
        t.onBody(data, n);
      } else {
        if (t.body.size() + n > kMaxJsonBytes)
          throw LoadError(
              fmt::format("the {} answer is over {} MiB, more than such an answer holds", t.what,
                          kMaxJsonBytes >> 20));
        t.body.append(data, n);
      }
    } catch (...) {
      t.error = std::current_exception();
      return 0;
    }
    return n;
  }

  CURL* h_ = nullptr;
  std::string display_, hostPort_;
  std::chrono::milliseconds connectTimeout_, timeout_;
  std::array<char, CURL_ERROR_SIZE> errors_{};
};

// JSON (PS3.18 F.2): the first value of attribute `tag` ("0020000E") as text, "" when absent.
std::string firstValue(const json& dataset, const char* tag) {
  if (!dataset.is_object()) return {};
  auto it = dataset.find(tag);
  if (it == dataset.end() || !it->is_object()) return {};
  auto values = it->find("Value");
  if (values == it->end() || !values->is_array() || values->empty()) return {};
  const json& v = values->front();
  if (v.is_string()) return v.get_ref<const std::string&>();
  if (v.is_number()) return v.dump();
  if (v.is_object()) {  // PN: {"Alphabetic": "Doe^John"}
    auto a = v.find("Alphabetic");
    if (a != v.end() && a->is_string()) return a->get_ref<const std::string&>();
  }
  return {};
}

// The items of sequence attribute `tag`; empty when absent or without a Value.
std::vector<json> items(const json& dataset, const char* tag) {
  std::vector<json> out;
  if (!dataset.is_object()) return out;
  auto it = dataset.find(tag);
  if (it == dataset.end() || !it->is_object()) return out;
  auto values = it->find("Value");
  if (values == it->end() || !values->is_array()) return out;
  for (const json& v : *values) out.push_back(v);
  return out;
}

json parseJson(const Session& session, const Transfer& t) {
  try {
    return json::parse(t.body);
  } catch (const json::exception&) {
    session.fail(fmt::format("{} answered the {} request with {} bytes that are not JSON",
                             session.hostPort(), t.what, t.body.size()));
  }
}

struct SeriesEntry {
  std::string uid, modality, description, number, instances;
};

std::string describe(const std::vector<SeriesEntry>& series, std::size_t i) {
  const SeriesEntry& s = series[i];
  return fmt::format("{}: {} ({}, \"{}\", {} instance(s))", i, s.uid, s.modality, s.description,
                     s.instances.empty() ? "?" : s.instances);
}

// Random text for a multipart boundary: 32 hex digits from the system's entropy.
std::string randomHex() {
  std::random_device rd;
  std::string out;
  for (int i = 0; i < 4; ++i) out += fmt::format("{:08x}", rd());
  return out;
}

}  // namespace

// ---- URLs ---------------------------------------------------------------------------------------

bool isDicomwebUrl(const std::string& url) {
  return startsWithNoCase(url, "dicomweb://") || startsWithNoCase(url, "dicomwebs://");
}

std::string DicomwebUrl::httpBase() const {
  std::string out = tls ? "https://" : "http://";
  out += host;
  if (port) out += ":" + std::to_string(port);
  return out + base;
}

std::string DicomwebUrl::hostPort() const {
  return port ? fmt::format("{}:{}", host, port) : host;
}

DicomwebUrl parseDicomwebUrl(const std::string& url) {
  const UrlParts u = splitUrl(url, false);
  const std::string form = "dicomweb[s]://HOST[:PORT]/BASE/studies/STUDY_UID[/series/SERIES_UID]";
  if (!u.error.empty()) io::fail(u.display, u.error);
  std::vector<std::string> segments;
  std::size_t at = 0;
  const std::string& path = u.path;
  while (at < path.size()) {
    const std::size_t next = path.find('/', at + 1);
    segments.push_back(
        path.substr(at + 1, next == std::string::npos ? std::string::npos : next - at - 1));
    at = next == std::string::npos ? path.size() : next;
  }
  if (!segments.empty() && segments.back().empty()) segments.pop_back();  // a trailing '/'
  DicomwebUrl out;
  out.tls = u.tls;
  out.host = u.host;
  out.port = u.port;
  std::size_t baseEnd = segments.size();
  const std::size_t n = segments.size();
  if (n >= 4 && segments[n - 4] == "studies" && segments[n - 2] == "series") {
    out.studyUid = segments[n - 3];
    out.seriesUid = segments[n - 1];
    baseEnd = n - 4;
  } else if (n >= 2 && segments[n - 2] == "studies") {
    out.studyUid = segments[n - 1];
    baseEnd = n - 2;
  } else if (std::find(segments.begin(), segments.end(), "studies") != segments.end()) {
    io::fail(u.display,
             "after /studies/ come a study UID and optionally /series/ and a series "
             "UID, nothing else (" +
                 form + ")");
  }
  if (!out.studyUid.empty() && !isUid(out.studyUid))
    io::fail(u.display,
             fmt::format("'{}' is not a study instance UID (digits and dots, at most 64)",
                         out.studyUid));
  if (!out.seriesUid.empty() && !isUid(out.seriesUid))
    io::fail(u.display, fmt::format("'{}' is not a series instance UID (digits and dots, at most "
                                    "64)",
                                    out.seriesUid));
  for (std::size_t i = 0; i < baseEnd; ++i) {
    if (!isPathSegment(segments[i]))
      io::fail(u.display,
               fmt::format("the path segment '{}' is not a plain name (letters, digits, - . _ ~)",
                           segments[i]));
    out.base += "/" + segments[i];
  }
  return out;
}

namespace io {

// ---- multipart ----------------------------------------------------------------------------------

MultipartReader::MultipartReader(std::string boundary, Callbacks callbacks)
    : delimiter_("\n--" + boundary), cb_(std::move(callbacks)), buf_("\n") {}
// (buf_ starts with a line feed: a body may open with its first delimiter, without CRLF before it.)

std::string MultipartReader::boundaryOf(const std::string& contentType) {
  const std::size_t semi = contentType.find(';');
  if (lower(trimmed(contentType.substr(0, semi))) != "multipart/related") return {};
  std::size_t at = semi;
  while (at != std::string::npos && at < contentType.size()) {
    ++at;  // past ';'
    const std::size_t eq = contentType.find('=', at);
    if (eq == std::string::npos) return {};
    const std::string name = lower(trimmed(contentType.substr(at, eq - at)));
    std::size_t v = eq + 1;
    while (v < contentType.size() && (contentType[v] == ' ' || contentType[v] == '\t')) ++v;
    std::string value;
    if (v < contentType.size() && contentType[v] == '"') {
      ++v;
      while (v < contentType.size() && contentType[v] != '"') {
        if (contentType[v] == '\\' && v + 1 < contentType.size()) ++v;
        value += contentType[v++];
      }
      if (v >= contentType.size()) return {};  // unterminated quote
      at = contentType.find(';', v);
    } else {
      at = contentType.find(';', v);
      value = trimmed(contentType.substr(v, at == std::string::npos ? std::string::npos : at - v));
    }
    if (name == "boundary") return value.size() <= 200 ? value : std::string();
  }
  return {};
}

void MultipartReader::headersDone() {
  ++parts_;
  if (cb_.onHeaders) cb_.onHeaders(parts_, headers_);
  state_ = State::Data;
}

void MultipartReader::feed(const char* data, std::size_t n) {
  buf_.append(data, n);
  while (true) {
    switch (state_) {
      case State::Preamble: {
        const std::size_t pos = buf_.find(delimiter_);
        if (pos == std::string::npos) {
          if (buf_.size() > delimiter_.size()) buf_.erase(0, buf_.size() - delimiter_.size());
          return;
        }
        buf_.erase(0, pos + delimiter_.size());
        state_ = State::AfterDelimiter;
        break;
      }
      case State::AfterDelimiter: {
        if (buf_.size() < 2) return;
        if (buf_.compare(0, 2, "--") == 0) {
          state_ = State::Done;
          buf_.clear();
          return;
        }
        const std::size_t eol = buf_.find('\n');
        if (eol == std::string::npos) {
          if (buf_.size() > 1024)
            throw LoadError("corrupt multipart body: no line end after a boundary");
          return;
        }
        for (std::size_t i = 0; i < eol; ++i)
          if (buf_[i] != ' ' && buf_[i] != '\t' && buf_[i] != '\r')
            throw LoadError("corrupt multipart body: text after a boundary on its line");
        buf_.erase(0, eol + 1);
        headers_.clear();
        state_ = State::Headers;
        break;
      }
      case State::Headers: {
        const std::size_t eol = buf_.find('\n');
        if (eol == std::string::npos) {
          if (buf_.size() > kMaxPartHeaderBytes)
            throw LoadError(
                fmt::format("corrupt multipart body: the headers of part {} run over {} KiB",
                            parts_ + 1, kMaxPartHeaderBytes >> 10));
          return;
        }
        std::string line = buf_.substr(0, eol);
        buf_.erase(0, eol + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) {
          headersDone();
          break;
        }
        if ((line.front() == ' ' || line.front() == '\t') && !headers_.empty()) {
          headers_.back().second += " " + trimmed(line);  // a folded header line
        } else {
          const std::size_t colon = line.find(':');
          if (colon == std::string::npos || headers_.size() >= 100)
            throw LoadError(fmt::format(
                "corrupt multipart body: part {} has a header line without a colon", parts_ + 1));
          headers_.emplace_back(lower(trimmed(line.substr(0, colon))),
                                trimmed(line.substr(colon + 1)));
        }
        break;
      }
      case State::Data: {
        const std::size_t pos = buf_.find(delimiter_);
        if (pos == std::string::npos) {
          // Keep what may still become a delimiter (and the CR before it); pass on the rest.
          if (buf_.size() > delimiter_.size()) {
            const std::size_t safe = buf_.size() - delimiter_.size();
            if (cb_.onData) cb_.onData(buf_.data(), safe);
            buf_.erase(0, safe);
          }
          return;
        }
        const std::size_t end = pos > 0 && buf_[pos - 1] == '\r' ? pos - 1 : pos;
        if (cb_.onData && end > 0) cb_.onData(buf_.data(), end);
        if (cb_.onEnd) cb_.onEnd();
        buf_.erase(0, pos + delimiter_.size());
        state_ = State::AfterDelimiter;
        break;
      }
      case State::Done:
        return;  // the epilogue is ignored
    }
  }
}

// ---- temporary directory ------------------------------------------------------------------------

PrivateTempDir::PrivateTempDir(const std::string& prefix) {
  std::error_code ec;
  const fs::path base = fs::temp_directory_path(ec);
  if (ec) throw LoadError("no temporary directory for the retrieved DICOM files: " + ec.message());
  std::string tmpl = (base / (prefix + "XXXXXX")).string();
  if (!::mkdtemp(tmpl.data()))
    throw LoadError(
        fmt::format("cannot make a temporary directory in {} for the retrieved DICOM "
                    "files: {}",
                    base.string(), std::strerror(errno)));
  ::chmod(tmpl.c_str(), 0700);
  path_ = tmpl;
}

PrivateTempDir::~PrivateTempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

// ---- retrieve -----------------------------------------------------------------------------------

namespace {

// The study's series, as QIDO-RS lists them, in SeriesInstanceUID order.
std::vector<SeriesEntry> listSeries(Session& session, const DicomwebUrl& url) {
  Transfer t;
  t.what = "QIDO-RS";
  t.url = url.httpBase() + "/studies/" + url.studyUid + "/series";
  t.headers = {"Accept: application/dicom+json"};
  session.perform(t);
  const std::string noStudy = fmt::format("no such study {} on {}", url.studyUid, url.hostPort());
  if (t.status == 404)
    session.fail(fmt::format("{} (HTTP 404; or no DICOMweb service under {})", noStudy,
                             url.base.empty() ? "/" : url.base));
  if (t.status == 204) session.fail(noStudy);
  if (t.status / 100 != 2)
    session.fail(
        fmt::format("{} answered HTTP {} to the QIDO-RS request for the series of study {}",
                    url.hostPort(), t.status, url.studyUid));
  if (trimmed(t.body).empty()) session.fail(noStudy);
  const json answer = parseJson(session, t);
  if (!answer.is_array())
    session.fail(fmt::format("{} answered the QIDO-RS request with JSON that is not a list",
                             url.hostPort()));
  std::vector<SeriesEntry> out;
  for (const json& item : answer) {
    SeriesEntry e;
    e.uid = firstValue(item, "0020000E");
    if (!isUid(e.uid)) continue;  // a listing entry without a usable series UID cannot be loaded
    e.modality = firstValue(item, "00080060");
    e.description = firstValue(item, "0008103E");
    e.number = firstValue(item, "00200011");
    e.instances = firstValue(item, "00201209");
    out.push_back(std::move(e));
  }
  if (out.empty()) session.fail(noStudy);
  std::sort(out.begin(), out.end(),
            [](const SeriesEntry& a, const SeriesEntry& b) { return a.uid < b.uid; });
  return out;
}

// One retrieved part at a time, into its own file in `dir`.
class PartWriter {
 public:
  explicit PartWriter(const fs::path& dir) : dir_(dir) {}
  ~PartWriter() { closeFile(); }
  PartWriter(const PartWriter&) = delete;
  PartWriter& operator=(const PartWriter&) = delete;

  void begin(std::size_t part, const std::vector<std::pair<std::string, std::string>>& headers) {
    part_ = part;
    for (const auto& [name, value] : headers)
      if (name == "content-type") {
        const std::string type = lower(trimmed(value.substr(0, value.find(';'))));
        if (type != "application/dicom")
          throw LoadError(fmt::format("part {} of the WADO-RS answer is {}, not application/dicom",
                                      part, value));
      }
    const fs::path file = dir_ / fmt::format("{:06}.dcm", part);
    fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd_ < 0)
      throw LoadError(fmt::format("cannot write retrieved instance {} to {}: {}", part,
                                  dir_.string(), std::strerror(errno)));
    bytes_ = 0;
  }
  void data(const char* p, std::size_t n) {
    const std::size_t head = std::min(n, prefix_.size() - std::min(bytes_, prefix_.size()));
    std::memcpy(prefix_.data() + std::min(bytes_, prefix_.size()), p, head);
    bytes_ += n;
    while (n > 0) {
      const ssize_t w = ::write(fd_, p, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0)
        throw LoadError(fmt::format("cannot write retrieved instance {} to {}: {}", part_,
                                    dir_.string(), std::strerror(errno)));
      p += w;
      n -= static_cast<std::size_t>(w);
    }
  }
  void end() {
    closeFile();
    // PS3.18: an application/dicom part is a PS3.10 file (128-byte preamble, then "DICM").
    if (bytes_ < prefix_.size() || std::memcmp(prefix_.data() + 128, "DICM", 4) != 0)
      throw LoadError(fmt::format(
          "part {} of the WADO-RS answer ({} bytes) is not a DICOM file (no DICM prefix)", part_,
          bytes_));
    ++files_;
  }
  std::size_t files() const { return files_; }

 private:
  void closeFile() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  fs::path dir_;
  int fd_ = -1;
  std::size_t part_ = 0, bytes_ = 0, files_ = 0;
  std::array<char, 132> prefix_{};
};

// WADO-RS: every instance of the series, as files in `dir`. Returns the bytes received.
std::uint64_t retrieveSeries(Session& session, const DicomwebUrl& url, const std::string& seriesUid,
                             const fs::path& dir, std::size_t budget, std::size_t& instances,
                             const std::function<void(const std::string&)>& progress) {
  Transfer t;
  t.what = "WADO-RS";
  t.url = url.httpBase() + "/studies/" + url.studyUid + "/series/" + seriesUid;
  t.headers = {"Accept: multipart/related; type=\"application/dicom\""};
  const std::string over = fmt::format(
      "the series download is over the memory budget of {} (LoadOptions::memoryBudgetBytes)",
      sizeText(budget));
  std::uint64_t announced = 0;  // MiB, 0: not announced
  t.onContentLength = [&](std::uint64_t length) {
    announced = (length + (1 << 20) - 1) >> 20;
    if (length > budget)
      throw LoadError(fmt::format("{}: the answer announces {}; refused before downloading", over,
                                  sizeText(length)));
  };
  PartWriter writer(dir);
  std::optional<MultipartReader> reader;
  t.onBody = [&](const char* p, std::size_t n) {
    if (t.received > budget)
      throw LoadError(
          fmt::format("{}: stopped after {} bytes; nothing was loaded", over, t.received));
    if (!reader) {
      const std::string boundary = MultipartReader::boundaryOf(t.contentType);
      if (boundary.empty())
        throw LoadError(fmt::format(
            "{} answered WADO-RS with Content-Type '{}', not multipart/related with a boundary",
            url.hostPort(), t.contentType));
      reader.emplace(boundary, MultipartReader::Callbacks{
                                   [&](std::size_t part, const auto& h) { writer.begin(part, h); },
                                   [&](const char* d, std::size_t m) { writer.data(d, m); },
                                   [&] { writer.end(); }});
    }
    reader->feed(p, n);
    reportProgress(progress, "receiving the series (MiB)", t.received >> 20, announced);
  };
  session.perform(t);
  const std::string noSeries =
      fmt::format("no such series {} in study {} on {}", seriesUid, url.studyUid, url.hostPort());
  if (t.status == 404) session.fail(noSeries);
  const std::string empty = fmt::format("series {} in study {} on {} holds no instances", seriesUid,
                                        url.studyUid, url.hostPort());
  if (t.status == 204) session.fail(empty);
  if (t.status / 100 != 2)
    session.fail(fmt::format("{} answered HTTP {} to the WADO-RS request for series {}",
                             url.hostPort(), t.status, seriesUid));
  if (!reader) session.fail(empty);
  if (!reader->complete())
    session.fail(
        fmt::format("the WADO-RS answer ended after {} bytes without its closing boundary "
                    "(cut off); nothing was loaded",
                    t.received));
  if (writer.files() == 0) session.fail(empty);
  instances = writer.files();
  return t.received;
}

}  // namespace

LoadedVolume loadDicomweb(const std::string& urlText, const LoadOptions& options) {
  const DicomwebUrl url = parseDicomwebUrl(urlText);
  if (url.studyUid.empty())
    fail(urlText,
         "names no study: expected dicomweb[s]://HOST[:PORT]/BASE/studies/STUDY_UID"
         "[/series/SERIES_UID]");
  const DicomwebCredential* credential = nullptr;
  try {
    credential = credentialFor(options.dicomwebCredentials, url.tls, url.host, url.port,
                               url.base + "/studies/");
  } catch (const LoadError& e) {
    fail(urlText, e.what());
  }
  Session session(urlText, url.hostPort(), credential, options.dicomwebConnectTimeout,
                  options.dicomwebTimeout);

  // 1. Find: the study's series (QIDO-RS), and the one to load.
  const std::vector<SeriesEntry> series = listSeries(session, url);
  LoadedVolume listing;
  for (std::size_t i = 0; i < series.size(); ++i) listing.series.push_back(describe(series, i));
  if (options.listSeriesOnly) return listing;
  const std::string found = fmt::format("{}", fmt::join(listing.series, "; "));
  std::size_t chosen = 0;
  auto indexOf = [&](const std::string& uid) {
    for (std::size_t i = 0; i < series.size(); ++i)
      if (series[i].uid == uid) return i;
    session.fail(fmt::format("no such series {} in study {} on {}; the study has: {}", uid,
                             url.studyUid, url.hostPort(), found));
  };
  if (!url.seriesUid.empty()) {
    if (!options.seriesUid.empty() && options.seriesUid != url.seriesUid)
      session.fail(fmt::format("the URL names series {} but the options ask for series {}",
                               url.seriesUid, options.seriesUid));
    chosen = indexOf(url.seriesUid);
  } else if (!options.seriesUid.empty()) {
    chosen = indexOf(options.seriesUid);
  } else if (options.seriesIndex) {
    if (*options.seriesIndex < 0 || static_cast<std::size_t>(*options.seriesIndex) >= series.size())
      session.fail(fmt::format("series index {} out of range; study {} on {} has {} series: {}",
                               *options.seriesIndex, url.studyUid, url.hostPort(), series.size(),
                               found));
    chosen = static_cast<std::size_t>(*options.seriesIndex);
  }
  const std::string& seriesUid = series[chosen].uid;

  // 2. Retrieve (WADO-RS) into a private directory, gone when this returns or throws.
  std::optional<PrivateTempDir> made;
  try {
    made.emplace("lensroom-dicomweb-");
  } catch (const LoadError& e) {
    fail(urlText, e.what());
  }
  const PrivateTempDir& dir = *made;
  std::size_t instances = 0;
  const std::uint64_t bytes = retrieveSeries(
      session, url, seriesUid, dir.path(), options.memoryBudgetBytes, instances, options.progress);

  // 3. Decode with the disk loader (its child process), naming the URL in its errors.
  LoadOptions disk = options;
  disk.seriesUid = seriesUid;
  disk.seriesIndex.reset();
  disk.registrationFile.clear();  // loadVolume applies it once, after this returns
  LoadedVolume out;
  auto named = [&](std::string what) {
    const std::string tmp = dir.path().string();
    for (std::size_t at; (at = what.find(tmp)) != std::string::npos;)
      what.replace(at, tmp.size(), "(retrieved series)");
    return what;
  };
  try {
    out = loadDicom(dir.path(), disk);
  } catch (const BudgetError& e) {
    throw BudgetError(fmt::format("{}: {}", urlText, named(e.what())), e.needed, e.budget);
  } catch (const LoadError& e) {
    fail(urlText, named(e.what()));
  }
  for (std::string& note : out.notes) note = named(note);
  out.notes.insert(
      out.notes.begin(),
      fmt::format("DICOMweb: series {} of study {} retrieved from {} ({} instance(s), "
                  "{})",
                  seriesUid, url.studyUid, url.hostPort(), instances, sizeText(bytes)));
  if (series.size() > 1)
    out.notes.push_back(
        fmt::format("{} series found; loaded series {} ({}); choose another by "
                    "UID or index",
                    series.size(), chosen, seriesUid));
  out.series = std::move(listing.series);
  return out;
}

}  // namespace io

// ---- store --------------------------------------------------------------------------------------

std::string dicomwebStore(const std::string& baseUrl, const std::string& studyUid,
                          const std::vector<std::uint8_t>& dicom,
                          const std::vector<DicomwebCredential>& credentials,
                          std::chrono::milliseconds connectTimeout,
                          std::chrono::milliseconds timeout) {
  DicomwebUrl url;
  try {
    url = parseDicomwebUrl(baseUrl);
  } catch (const LoadError& e) {
    throw DicomwebError(e.what());
  }
  url.studyUid = studyUid;
  url.seriesUid.clear();
  const std::string display =
      fmt::format("{}://{}{}/studies/{}", url.tls ? "dicomwebs" : "dicomweb", url.hostPort(),
                  url.base, studyUid);
  if (!isUid(studyUid))
    throw DicomwebError(
        fmt::format("{}: '{}' is not a study instance UID (digits and dots, at "
                    "most 64)",
                    display, studyUid));
  if (dicom.size() < 132 || std::memcmp(dicom.data() + 128, "DICM", 4) != 0)
    throw DicomwebError(
        fmt::format("{}: the object to store is not a DICOM file (no DICM prefix)", display));
  try {
    const DicomwebCredential* credential =
        credentialFor(credentials, url.tls, url.host, url.port, url.base + "/studies/");
    Session session(display, url.hostPort(), credential, connectTimeout, timeout);
    // A boundary that the object does not contain (random: a clash is all but impossible).
    const std::string_view bytes(reinterpret_cast<const char*>(dicom.data()), dicom.size());
    std::string boundary;
    do boundary = "lensroom-" + randomHex();
    while (bytes.find(boundary) != std::string_view::npos);
    std::string body;
    body.reserve(dicom.size() + 200);
    body += "--";
    body += boundary;
    body += "\r\nContent-Type: application/dicom\r\n\r\n";
    body += bytes;
    body += "\r\n--";
    body += boundary;
    body += "--\r\n";
    Transfer t;
    t.what = "STOW-RS";
    t.url = url.httpBase() + "/studies/" + studyUid;
    t.postBody = &body;
    t.headers = {
        "Content-Type: multipart/related; type=\"application/dicom\"; boundary=" + boundary,
        "Accept: application/dicom+json", "Expect:"};
    session.perform(t);
    const bool ok = t.status / 100 == 2;
    json answer;
    if (!trimmed(t.body).empty()) {
      try {
        answer = json::parse(t.body);
      } catch (const json::exception&) {
        if (ok)
          session.fail(
              fmt::format("{} answered the STOW-RS request with {} bytes that are not "
                          "JSON",
                          url.hostPort(), t.body.size()));
      }
    }
    if (answer.is_array() && answer.size() == 1) answer = json(answer.front());
    const std::vector<json> failed = items(answer, "00081198");
    if (!failed.empty()) {
      const std::string reason = firstValue(failed.front(), "00081197");
      std::string meaning;
      if (!reason.empty()) {
        const long code = std::strtol(reason.c_str(), nullptr, 10);
        // PS3.18 table I.2-1's failure reasons and the processing failure Orthanc reports.
        meaning = code == 0x0110   ? "processing failure (for Orthanc: the instance is not of "
                                     "this study, or could not be stored)"
                  : code == 0x0122 ? "SOP class not supported"
                  : code == 0xA700 ? "out of resources"
                  : code == 0xA900 ? "data set does not match the SOP class"
                  : code == 0xC000 ? "cannot understand"
                  : code == 0xC122 ? "transfer syntax not supported"
                                   : "see PS3.4 for the code";
        meaning = fmt::format(": failure reason {} (0x{:04X}, {})", code, code, meaning);
      }
      session.fail(fmt::format("{} refused to store the instance (HTTP {}){}", url.hostPort(),
                               t.status, meaning));
    }
    if (t.status == 404)
      session.fail(fmt::format("{} has no STOW-RS service at {}/studies (HTTP 404)", url.hostPort(),
                               url.base));
    if (!ok)
      session.fail(
          fmt::format("{} answered HTTP {} to the STOW-RS request", url.hostPort(), t.status));
    const std::vector<json> stored = items(answer, "00081199");
    if (stored.empty())
      session.fail(
          fmt::format("{} answered STOW-RS without a ReferencedSOPSequence (0008,1199): "
                      "the instance was not stored",
                      url.hostPort()));
    const std::string uid = firstValue(stored.front(), "00081155");
    if (uid.empty())
      session.fail(fmt::format("{} answered STOW-RS without the stored ReferencedSOPInstanceUID",
                               url.hostPort()));
    return uid;
  } catch (const DicomwebError&) {
    throw;
  } catch (const LoadError& e) {
    throw DicomwebError(e.what());
  }
}

}  // namespace lensroom
