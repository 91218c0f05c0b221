// DICOMweb: URLs, the multipart reader, credentials and failures against a scripted HTTP server on
// loopback (it answers what a test tells it to, and records what it was asked), and retrieve and
// store against a real PACS (Debian's Orthanc with its DICOMweb plugin,
// tests/core/orthanc_fixture.h). Facts of pydicom's CT5N (five CT slices, 16x16, one series) were
// read with pydicom.
#include <gtest/gtest.h>

#include <poll.h>

#include <atomic>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include <gdcmDataSet.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmPhotometricInterpretation.h>

#include "renderer/core/io/dicomweb.h"
#include "renderer/core/io/load.h"
#include "renderer/core/io/secondary_capture.h"
#include "tests/core/io_test_writers.h"
#include "tests/core/io_util.h"
#include "tests/core/orthanc_fixture.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;
using lensroom::test::errorOf;

namespace {

const fs::path kCt5n =
    "/usr/lib/python3/dist-packages/pydicom/data/test_files/dicomdirtests/98892001/CT5N";
// CT5N's study and series, read with pydicom.
const std::string kCt5nStudy = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.1";
const std::string kCt5nSeries = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
// The study every file of tests/core/io_test_writers.h belongs to.
const std::string kWrittenStudy = "1.2.826.0.1.3680043.2.1125.7";

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = static_cast<unsigned char>(in[i]) << 16 |
                       static_cast<unsigned char>(in[i + 1]) << 8 |
                       static_cast<unsigned char>(in[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += k[(v >> s) & 63];
  }
  if (i + 1 == in.size()) {
    const unsigned v = static_cast<unsigned char>(in[i]) << 16;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == in.size()) {
    const unsigned v =
        static_cast<unsigned char>(in[i]) << 16 | static_cast<unsigned char>(in[i + 1]) << 8;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += k[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

// TMPDIR pointed at a fresh directory while a test runs: the loader's private directories go
// there, and every one must be gone afterwards, whatever the load did.
class ScratchTmp {
 public:
  explicit ScratchTmp(const std::string& name) : dir_(test::scratchDir("dicomweb-tmp-" + name)) {
    if (const char* old = std::getenv("TMPDIR")) old_ = old;
    ::setenv("TMPDIR", dir_.c_str(), 1);
  }
  ~ScratchTmp() {
    if (old_)
      ::setenv("TMPDIR", old_->c_str(), 1);
    else
      ::unsetenv("TMPDIR");
    fs::remove_all(dir_);
  }
  // The loader's directories still there (lensroom-dicomweb-*).
  std::size_t leftovers() const {
    std::size_t n = 0;
    for (const auto& e : fs::directory_iterator(dir_))
      n += e.path().filename().string().starts_with("lensroom-dicomweb-");
    return n;
  }

 private:
  fs::path dir_;
  std::optional<std::string> old_;
};

// A scripted HTTP/1.1 server on loopback: one request per connection; `answer` gets the request
// (head and body) and returns the raw response, or "" to hold the connection open unanswered
// until the server stops.
class ScriptedHttp {
 public:
  using Answer = std::function<std::string(const std::string& request)>;
  explicit ScriptedHttp(Answer answer) : answer_(std::move(answer)) {
    listen_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::bind(listen_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_EQ(::listen(listen_, 8), 0);
    socklen_t len = sizeof a;
    ::getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~ScriptedHttp() {
    stop_ = true;
    thread_.join();
    ::close(listen_);
  }
  int port() const { return port_; }
  std::string url(const std::string& path) const {
    return "dicomweb://127.0.0.1:" + std::to_string(port_) + path;
  }
  std::vector<std::string> requests() const {
    std::lock_guard lock(mutex_);
    return requests_;
  }

 private:
  bool readable(int fd) const {
    pollfd p{fd, POLLIN, 0};
    return ::poll(&p, 1, 20) > 0;
  }
  void run() {
    while (!stop_) {
      if (!readable(listen_)) continue;
      const int fd = ::accept4(listen_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd < 0) continue;
      std::string request;
      char buf[4096];
      std::size_t need = std::string::npos;
      while (!stop_ && request.size() < need) {
        if (!readable(fd)) continue;
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n <= 0) break;
        request.append(buf, static_cast<std::size_t>(n));
        const std::size_t head = request.find("\r\n\r\n");
        if (head != std::string::npos && need == std::string::npos) {
          std::size_t length = 0;
          std::string lower = request.substr(0, head);
          for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
          const std::size_t cl = lower.find("\r\ncontent-length:");
          if (cl != std::string::npos) length = std::stoul(lower.substr(cl + 17));
          need = head + 4 + length;
        }
      }
      {
        std::lock_guard lock(mutex_);
        requests_.push_back(request);
      }
      const std::string response = answer_(request);
      if (response.empty()) {
        while (!stop_) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      } else {
        std::size_t at = 0;
        while (at < response.size()) {
          const ssize_t w = ::send(fd, response.data() + at, response.size() - at, MSG_NOSIGNAL);
          if (w <= 0) break;
          at += static_cast<std::size_t>(w);
        }
      }
      ::close(fd);
    }
  }

  Answer answer_;
  int listen_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  mutable std::mutex mutex_;
  std::vector<std::string> requests_;
};

std::string httpAnswer(const std::string& status, const std::string& contentType,
                       const std::string& body, bool withLength = true) {
  std::string out = "HTTP/1.1 " + status + "\r\nConnection: close\r\n";
  if (!contentType.empty()) out += "Content-Type: " + contentType + "\r\n";
  if (withLength) out += "Content-Length: " + std::to_string(body.size()) + "\r\n";
  return out + "\r\n" + body;
}

// A QIDO-RS series listing of the given series UIDs.
std::string qidoListing(const std::vector<std::string>& uids) {
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& uid : uids)
    list.push_back({{"0020000E", {{"vr", "UI"}, {"Value", {uid}}}},
                    {"00080060", {{"vr", "CS"}, {"Value", {"CT"}}}}});
  return list.dump();
}

// Answers QIDO-RS with one series and WADO-RS with `wado` (a whole raw response).
ScriptedHttp::Answer qidoThen(const std::string& series, std::string wado) {
  return [series, wado](const std::string& request) {
    if (request.starts_with("GET /dicom-web/studies/1.2.3/series HTTP/1.1\r\n"))
      return httpAnswer("200 OK", "application/dicom+json", qidoListing({series}));
    return wado;
  };
}

// Two slices of tests/core/io_test_writers.h, series `uid`.
std::vector<std::string> writtenSlices(const std::string& uid, int base) {
  std::vector<std::string> out;
  for (int s = 0; s < 2; ++s) {
    test::DicomSlice d;
    d.seriesUid = uid;
    d.position = "0\\0\\" + std::to_string(s * 2);
    for (int p = 0; p < 12; ++p) d.pixels.push_back(static_cast<std::int16_t>(base + 10 * s + p));
    const std::vector<unsigned char> b = test::dicom(d, s + 1);
    out.emplace_back(b.begin(), b.end());
  }
  return out;
}

std::string multipart(const std::string& boundary, const std::vector<std::string>& parts,
                      const std::string& type = "application/dicom") {
  std::string body;
  for (const std::string& p : parts)
    body += "--" + boundary + "\r\nContent-Type: " + type + "\r\n\r\n" + p + "\r\n";
  return body + "--" + boundary + "--\r\n";
}

void expectSameVolume(const LoadedVolume& a, const LoadedVolume& b) {
  ASSERT_EQ(a.frames.size(), 1u);
  ASSERT_EQ(b.frames.size(), 1u);
  const Volume &va = a.frames[0], &vb = b.frames[0];
  EXPECT_EQ(va.dims, vb.dims);
  EXPECT_EQ(va.worldFromVoxel, vb.worldFromVoxel);
  EXPECT_EQ(va.storedType, vb.storedType);
  EXPECT_EQ(va.voxels, vb.voxels);  // every sample, exactly
  EXPECT_EQ(a.study, b.study);
  EXPECT_EQ(a.seriesUid, b.seriesUid);
}

}  // namespace

// ---- URLs ---------------------------------------------------------------------------------------

TEST(DicomwebUrl, FormsItAcceptsAndWhatTheyName) {
  const DicomwebUrl a =
      parseDicomwebUrl("dicomweb://PACS.example:8042/dicom-web/studies/1.2.3/series/4.5.6");
  EXPECT_FALSE(a.tls);
  EXPECT_EQ(a.host, "pacs.example");
  EXPECT_EQ(a.port, 8042);
  EXPECT_EQ(a.base, "/dicom-web");
  EXPECT_EQ(a.studyUid, "1.2.3");
  EXPECT_EQ(a.seriesUid, "4.5.6");
  EXPECT_EQ(a.httpBase(), "http://pacs.example:8042/dicom-web");
  const DicomwebUrl b = parseDicomwebUrl("dicomwebs://pacs/a/b/studies/1.2.3/");
  EXPECT_TRUE(b.tls);
  EXPECT_EQ(b.port, 0);
  EXPECT_EQ(b.base, "/a/b");
  EXPECT_EQ(b.seriesUid, "");
  EXPECT_EQ(b.httpBase(), "https://pacs/a/b");
  const DicomwebUrl c = parseDicomwebUrl("dicomweb://[::1]:99/studies/7");
  EXPECT_EQ(c.host, "[::1]");
  EXPECT_EQ(c.base, "");
  EXPECT_EQ(c.httpBase(), "http://[::1]:99");
  EXPECT_EQ(guessFormat("dicomweb://pacs/dicom-web/studies/1.2"), "dicomweb");
  EXPECT_EQ(guessFormat("DICOMWEBS://pacs/dicom-web/studies/1.2"), "dicomweb");
  EXPECT_EQ(guessFormat("/data/dicomweb.nii"), "nifti");
}

TEST(DicomwebUrl, UserinfoIsRefusedWithoutShowingIt) {
  const std::string e = errorOf("dicomweb://alice:s3cret-pw@pacs:8042/dicom-web/studies/1.2.3");
  EXPECT_TRUE(contains(e, "put them in the DICOMweb credentials of the configuration")) << e;
  EXPECT_TRUE(contains(e, "dicomweb://pacs:8042/dicom-web/studies/1.2.3")) << e;
  EXPECT_FALSE(contains(e, "s3cret-pw")) << e;
  EXPECT_FALSE(contains(e, "alice")) << e;
}

TEST(DicomwebUrl, MalformedUrlsAreClearErrors) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"dicomweb://pacs/dicom-web", "names no study"},
      {"dicomweb://pacs/dicom-web/studies/1.2.x", "is not a study instance UID"},
      {"dicomweb://pacs/studies/1.2/series/..", "is not a series instance UID"},
      {"dicomweb://pacs/studies/1.2/series/../etc", "after /studies/"},
      {"dicomweb://pacs/studies/1.2/series/3/instances/4", "after /studies/"},
      {"dicomweb://pacs/studies/1.2?x=1", "query or fragment"},
      {"dicomweb://:80/studies/1.2", "no host"},
      {"dicomweb://pacs:99999/studies/1.2", "port"},
      {"dicomweb://pa cs/studies/1.2", "host"},
      {"dicomweb://pacs/a%2fb/studies/1.2", "not a plain name"}};
  for (const auto& [url, want] : cases) {
    const std::string e = errorOf(url);
    EXPECT_TRUE(contains(e, want)) << url << " -> " << e;
  }
}

// ---- multipart ----------------------------------------------------------------------------------

TEST(DicomwebMultipart, PartsComeOutTheSameInPiecesOfAnySize) {
  // Part bodies with CR, LF, dashes and most of the delimiter inside them.
  const std::vector<std::string> parts = {std::string("one\r\n--b \r\x00two", 14),
                                          "\r\n\r\n-b o--\n--bo", "", "last\r"};
  std::string body = "preamble\r\n";
  for (const std::string& p : parts)
    body += "--b o \r\nContent-Type: application/dicom\r\nX-Folded: a\r\n  b\r\n\r\n" + p + "\r\n";
  body += "--b o--\r\nepilogue";
  EXPECT_EQ(io::MultipartReader::boundaryOf(
                "Multipart/Related; type=\"application/dicom\"; boundary=\"b o\""),
            "b o");
  for (const std::size_t piece : {std::size_t{1}, std::size_t{2}, std::size_t{7}, body.size()}) {
    SCOPED_TRACE(piece);
    std::vector<std::string> got;
    std::vector<std::string> folded;
    io::MultipartReader r("b o",
                          {[&](std::size_t, const auto& headers) {
                             got.emplace_back();
                             folded.push_back(headers.at(1).second);
                             EXPECT_EQ(headers.at(0).first, "content-type");
                           },
                           [&](const char* d, std::size_t n) { got.back().append(d, n); }, [] {}});
    for (std::size_t at = 0; at < body.size(); at += piece)
      r.feed(body.data() + at, std::min(piece, body.size() - at));
    EXPECT_TRUE(r.complete());
    EXPECT_EQ(got, parts);
    EXPECT_EQ(folded, std::vector<std::string>(parts.size(), "a b"));
  }
}

TEST(DicomwebMultipart, BoundariesLineEndsAndCorruptBodies) {
  using R = io::MultipartReader;
  EXPECT_EQ(R::boundaryOf("multipart/related; boundary=abc; type=\"application/dicom\""), "abc");
  EXPECT_EQ(R::boundaryOf("multipart/related;boundary=\"a\\\"b\""), "a\"b");
  EXPECT_EQ(R::boundaryOf("multipart/mixed; boundary=abc"), "");
  EXPECT_EQ(R::boundaryOf("multipart/related; type=x"), "");
  EXPECT_EQ(R::boundaryOf("multipart/related; boundary=\"abc"), "");
  // Bare LF line ends, and a body that opens with its first delimiter.
  std::string got;
  R lf("x", {{}, [&](const char* d, std::size_t n) { got.append(d, n); }, {}});
  const std::string bare = "--x\nContent-Type: application/dicom\n\nDATA\n--x--\n";
  lf.feed(bare.data(), bare.size());
  EXPECT_TRUE(lf.complete());
  EXPECT_EQ(got, "DATA");
  EXPECT_EQ(lf.parts(), 1u);
  // Cut off before the closing delimiter: not complete.
  R cut("x", {});
  const std::string partial = "--x\r\n\r\nDATA\r\n--x\r\n\r\nMORE";
  cut.feed(partial.data(), partial.size());
  EXPECT_FALSE(cut.complete());
  // Text after a boundary, a header line without a colon: refused.
  for (const std::string& bad :
       {std::string("--x junk\r\n\r\n"), std::string("--x\r\nno colon\r\n")}) {
    R r("x", {});
    EXPECT_THROW(r.feed(bad.data(), bad.size()), LoadError) << bad;
  }
}

// ---- against a scripted server ------------------------------------------------------------------

TEST(DicomwebScripted, TheLongestMatchingCredentialPrefixIsSent) {
  const ScratchTmp tmp("credentials");
  ScriptedHttp server([](const std::string&) { return httpAnswer("401 Unauthorized", "", ""); });
  const std::string p = std::to_string(server.port());
  LoadOptions o;
  o.dicomwebCredentials = {
      {"dicomweb://127.0.0.1:" + p, "wide", "pw-wide", ""},
      {"dicomweb://127.0.0.1:" + p + "/dicom-web/", "narrow", "pw-narrow", ""},
      {"dicomweb://127.0.0.1:" + p + "/dicom-webx", "x", "pw-x", ""},
      {"dicomweb://127.0.0.1:1/dicom-web/studies", "port", "pw-port", ""},
      {"dicomwebs://127.0.0.1:" + p + "/dicom-web/studies", "tls", "pw-tls", ""},
      {"http://127.0.0.1:" + p + "/token", "", "", "tok-123"}};
  const std::string e = errorOf(server.url("/dicom-web/studies/1.2.3"), o);
  EXPECT_TRUE(contains(
      e, "127.0.0.1:" + p + " refused the request (HTTP 401): check the DICOMweb credentials"))
      << e;
  EXPECT_FALSE(contains(e, "pw-")) << e;
  errorOf(server.url("/other/studies/1.2.3"), o);
  errorOf(server.url("/token/studies/1.2.3"), o);
  o.dicomwebCredentials.clear();
  errorOf(server.url("/dicom-web/studies/1.2.3"), o);
  const std::vector<std::string> r = server.requests();
  ASSERT_EQ(r.size(), 4u);
  EXPECT_TRUE(r[0].starts_with("GET /dicom-web/studies/1.2.3/series HTTP/1.1\r\n")) << r[0];
  EXPECT_TRUE(contains(r[0], "Authorization: Basic " + base64("narrow:pw-narrow") + "\r\n"))
      << r[0];
  EXPECT_TRUE(contains(r[0], "Accept: application/dicom+json\r\n")) << r[0];
  EXPECT_TRUE(contains(r[1], "Authorization: Basic " + base64("wide:pw-wide") + "\r\n")) << r[1];
  EXPECT_TRUE(contains(r[2], "Authorization: Bearer tok-123\r\n")) << r[2];
  EXPECT_FALSE(contains(r[3], "Authorization:")) << r[3];
  // A credential whose prefix carries userinfo is a configuration error that does not show it.
  o.dicomwebCredentials = {{"dicomweb://bob:pw-in-prefix@127.0.0.1:" + p, "", "", ""}};
  const std::string bad = errorOf(server.url("/dicom-web/studies/1.2.3"), o);
  EXPECT_TRUE(contains(bad, "DICOMweb credential 0")) << bad;
  EXPECT_FALSE(contains(bad, "pw-in-prefix")) << bad;
  EXPECT_EQ(tmp.leftovers(), 0u);
}

TEST(DicomwebScripted, AQuotedBoundaryAndCrlfPartsLoadLikeTheFiles) {
  const ScratchTmp tmp("quoted");
  const std::string uid = "1.2.826.0.1.3680043.2.1125.1";
  const std::vector<std::string> slices = writtenSlices(uid, 1000);
  ScriptedHttp server(qidoThen(
      uid, httpAnswer("200 OK", "multipart/related; type=\"application/dicom\"; boundary=\"a:b c\"",
                      multipart("a:b c", slices), false)));
  const LoadedVolume web = loadVolume(server.url("/dicom-web/studies/1.2.3"));
  EXPECT_EQ(web.format, "dicomweb");
  const fs::path dir = test::scratchDir("quoted-files");
  for (std::size_t i = 0; i < slices.size(); ++i)
    test::writeBytes(dir / std::to_string(i),
                     std::vector<unsigned char>(slices[i].begin(), slices[i].end()));
  expectSameVolume(web, loadVolume(dir));
  EXPECT_TRUE(contains(web.notes.at(0), "DICOMweb: series " + uid +
                                            " of study 1.2.3 retrieved from "
                                            "127.0.0.1:" +
                                            std::to_string(server.port()) + " (2 instance(s)"))
      << web.notes.at(0);
  const std::vector<std::string> r = server.requests();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_TRUE(r[1].starts_with("GET /dicom-web/studies/1.2.3/series/" + uid + " HTTP/1.1\r\n"));
  EXPECT_TRUE(contains(r[1], "Accept: multipart/related; type=\"application/dicom\"\r\n")) << r[1];
  fs::remove_all(dir);
  EXPECT_EQ(tmp.leftovers(), 0u);
}

TEST(DicomwebScripted, BadAnswersAreClearErrors) {
  const ScratchTmp tmp("bad-answers");
  const std::string uid = "1.2.826.0.1.3680043.2.1125.1";
  const std::vector<std::string> slices = writtenSlices(uid, 1000);
  const std::string type = "multipart/related; type=\"application/dicom\"; boundary=q";
  struct Case {
    std::string wado, want;
  };
  const std::vector<Case> cases = {
      {httpAnswer("200 OK", type, multipart("q", {slices[0], "hello"}, "text/plain"), false),
       "part 1 of the WADO-RS answer is text/plain, not application/dicom"},
      {httpAnswer("200 OK", type, multipart("q", {slices[0], "not dicom at all"}), false),
       "part 2 of the WADO-RS answer (16 bytes) is not a DICOM file (no DICM prefix)"},
      {httpAnswer("200 OK", type, multipart("q", slices).substr(0, 500), false),
       "without its closing boundary (cut off)"},
      {httpAnswer("200 OK", type, "--q--\r\n", false),
       "series " + uid + " in study 1.2.3 on 127.0.0.1:"},
      {httpAnswer("200 OK", "application/dicom", slices[0], false),
       "not multipart/related with a boundary"},
      {httpAnswer("404 Not Found", "application/json", "{}"),
       "no such series " + uid + " in study 1.2.3 on 127.0.0.1:"},
      {httpAnswer("403 Forbidden", "", ""), "refused the request (HTTP 403)"},
      {httpAnswer("500 Internal Server Error", "", ""), "answered HTTP 500 to the WADO-RS request"},
      // The instance itself is decoded by the disk loader; its errors name the URL.
      {httpAnswer("200 OK", type, multipart("q", {slices[0].substr(0, 400)}), false),
       "(retrieved series)/000001.dcm"}};
  for (const Case& c : cases) {
    ScriptedHttp server(qidoThen(uid, c.wado));
    const std::string url = server.url("/dicom-web/studies/1.2.3");
    const std::string e = errorOf(url);
    EXPECT_TRUE(contains(e, c.want)) << e;
    EXPECT_TRUE(e.starts_with(url + ": ")) << e;
    EXPECT_EQ(tmp.leftovers(), 0u) << e;
  }
  // QIDO-RS answers that are not a listing.
  for (const auto& [qido, want] : std::vector<std::pair<std::string, std::string>>{
           {httpAnswer("200 OK", "application/dicom+json", "[]"), "no such study 1.2.3 on"},
           {httpAnswer("204 No Content", "", ""), "no such study 1.2.3 on"},
           {httpAnswer("404 Not Found", "", ""), "no such study 1.2.3 on"},
           {httpAnswer("200 OK", "application/dicom+json", "[{"), "that are not JSON"},
           {httpAnswer("200 OK", "application/dicom+json", "{}"), "JSON that is not a list"}}) {
    ScriptedHttp server([&](const std::string&) { return qido; });
    const std::string e = errorOf(server.url("/dicom-web/studies/1.2.3"));
    EXPECT_TRUE(contains(e, want)) << e;
  }
}

TEST(DicomwebScripted, TimeoutsAndRefusedConnections) {
  const ScratchTmp tmp("timeouts");
  // Connected, never answered: the total timeout.
  ScriptedHttp silent([](const std::string&) { return std::string(); });
  LoadOptions o;
  o.dicomwebTimeout = std::chrono::milliseconds(300);
  const std::string e = errorOf(silent.url("/dicom-web/studies/1.2.3"), o);
  EXPECT_TRUE(contains(e,
                       "did not finish answering the QIDO-RS request within 0.3 s (the DICOMweb "
                       "timeout"))
      << e;
  // Answering the series download slowly: stopped by the same timeout, nothing left behind.
  const std::string uid = "1.2.826.0.1.3680043.2.1125.1";
  ScriptedHttp slow(qidoThen(uid, ""));
  const std::string s = errorOf(slow.url("/dicom-web/studies/1.2.3"), o);
  EXPECT_TRUE(contains(s, "the WADO-RS request within 0.3 s")) << s;
  EXPECT_EQ(tmp.leftovers(), 0u);
  // A listener whose accept queue is full: the kernel drops further SYNs, the connection never
  // completes, and the connect timeout ends the wait.
  const int full = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(full, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(full, 0), 0);
  socklen_t len = sizeof a;
  ::getsockname(full, reinterpret_cast<sockaddr*>(&a), &len);
  std::vector<int> fillers;
  for (int i = 0; i < 3; ++i) {
    fillers.push_back(::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    ::connect(fillers.back(), reinterpret_cast<sockaddr*>(&a), sizeof a);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  LoadOptions c;
  c.dicomwebConnectTimeout = std::chrono::milliseconds(300);
  const std::string fullPort = std::to_string(ntohs(a.sin_port));
  const std::string ct =
      errorOf("dicomweb://127.0.0.1:" + fullPort + "/dicom-web/studies/1.2.3", c);
  EXPECT_TRUE(contains(ct, "no connection to 127.0.0.1:" + fullPort +
                               " within 0.3 s (the DICOMweb connect timeout)"))
      << ct;
  for (int f : fillers) ::close(f);
  ::close(full);
  // Nothing listening.
  const int port = test::freePort();
  const std::string r =
      errorOf("dicomweb://127.0.0.1:" + std::to_string(port) + "/dicom-web/studies/1.2.3");
  EXPECT_TRUE(contains(r, "cannot connect to 127.0.0.1:" + std::to_string(port))) << r;
}

// ---- Secondary Capture (no PACS needed) ---------------------------------------------------------

namespace {
// 7x5, every pixel different, alpha varying (it must be dropped).
Image testImage() {
  Image im(7, 5);
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      std::uint8_t* p = im.pixel(x, y);
      p[0] = static_cast<std::uint8_t>(30 * x + 1);
      p[1] = static_cast<std::uint8_t>(50 * y + 2);
      p[2] = static_cast<std::uint8_t>(255 - 7 * (x + 7 * y));
      p[3] = static_cast<std::uint8_t>(x * y);
    }
  return im;
}

std::string element(const gdcm::DataSet& ds, std::uint16_t g, std::uint16_t e) {
  if (!ds.FindDataElement(gdcm::Tag(g, e))) return "(absent)";
  const gdcm::ByteValue* bv = ds.GetDataElement(gdcm::Tag(g, e)).GetByteValue();
  std::string s = bv ? std::string(bv->GetPointer(), bv->GetLength()) : std::string();
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

// Reads a Secondary Capture back with GDCM and checks its pixels against `im` and its attributes.
void expectCaptureOf(const std::string& bytes, const Image& im, const StudyInfo& study,
                     const SecondaryCapture& sc, const std::string& description) {
  gdcm::ImageReader reader;
  std::istringstream in(bytes);
  reader.SetStream(in);
  ASSERT_TRUE(reader.Read());
  const gdcm::Image& img = reader.GetImage();
  ASSERT_EQ(img.GetDimension(0), 7u);
  ASSERT_EQ(img.GetDimension(1), 5u);
  EXPECT_EQ(img.GetPixelFormat().GetSamplesPerPixel(), 3);
  EXPECT_EQ(img.GetPixelFormat().GetBitsAllocated(), 8);
  EXPECT_EQ(img.GetPhotometricInterpretation(), gdcm::PhotometricInterpretation::RGB);
  EXPECT_EQ(img.GetPlanarConfiguration(), 0u);
  std::vector<char> buf(img.GetBufferLength());
  ASSERT_EQ(buf.size(), 7u * 5u * 3u);
  ASSERT_TRUE(img.GetBuffer(buf.data()));
  std::size_t differ = 0;
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 7; ++x)
      for (int c = 0; c < 3; ++c)
        differ += static_cast<std::uint8_t>(buf[(y * 7 + x) * 3 + c]) != im.pixel(x, y)[c];
  EXPECT_EQ(differ, 0u);
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  EXPECT_EQ(element(ds, 0x0008, 0x0016), "1.2.840.10008.5.1.4.1.1.7");
  EXPECT_EQ(element(ds, 0x0008, 0x0018), sc.sopInstanceUid);
  EXPECT_EQ(element(ds, 0x0020, 0x000e), sc.seriesInstanceUid);
  EXPECT_EQ(element(ds, 0x0020, 0x000d), study.studyInstanceUid);
  EXPECT_EQ(element(ds, 0x0010, 0x0010), study.patientName);
  EXPECT_EQ(element(ds, 0x0010, 0x0020), study.patientId);
  EXPECT_EQ(element(ds, 0x0008, 0x0020), study.studyDate);
  EXPECT_EQ(element(ds, 0x0008, 0x0060), "OT");
  EXPECT_EQ(element(ds, 0x0008, 0x0064), "WSD");
  EXPECT_EQ(element(ds, 0x0008, 0x103e), description);
  EXPECT_EQ(element(ds, 0x0008, 0x0023).size(), 8u);  // ContentDate YYYYMMDD
  EXPECT_EQ(element(ds, 0x0008, 0x0033).size(), 6u);  // ContentTime HHMMSS
  EXPECT_EQ(element(ds, 0x0028, 0x0004), "RGB");
}

StudyInfo ct5nStudy() {
  StudyInfo s;  // CT5N's, read with pydicom
  s.patientName = "Doe^Peter";
  s.patientId = "98890234";
  s.studyDate = "20010101";
  s.studyInstanceUid = kCt5nStudy;
  return s;
}
}  // namespace

TEST(SecondaryCapture, PixelsAndAttributesReadBackWithGdcm) {
  const Image im = testImage();
  const StudyInfo study = ct5nStudy();
  const SecondaryCapture sc = makeSecondaryCapture(im, study, "Lensroom view");
  EXPECT_NE(sc.seriesInstanceUid, sc.sopInstanceUid);
  expectCaptureOf(std::string(sc.bytes.begin(), sc.bytes.end()), im, study, sc, "Lensroom view");
  // Two captures: new UIDs each time, or the series given.
  const SecondaryCapture again = makeSecondaryCapture(im, study, "x", sc.seriesInstanceUid);
  EXPECT_EQ(again.seriesInstanceUid, sc.seriesInstanceUid);
  EXPECT_NE(again.sopInstanceUid, sc.sopInstanceUid);
  EXPECT_NE(makeSecondaryCapture(im, study, "x").seriesInstanceUid, sc.seriesInstanceUid);
}

TEST(SecondaryCapture, RefusesWhatItCannotWrite) {
  const StudyInfo study = ct5nStudy();
  EXPECT_THROW(makeSecondaryCapture(Image(), study, "x"), SecondaryCaptureError);
  Image wrong(2, 2);
  wrong.rgba.resize(3);
  EXPECT_THROW(makeSecondaryCapture(wrong, study, "x"), SecondaryCaptureError);
  StudyInfo noStudy = study;
  noStudy.studyInstanceUid = "";
  try {
    makeSecondaryCapture(testImage(), noStudy, "x");
    ADD_FAILURE() << "written without a study";
  } catch (const SecondaryCaptureError& e) {
    EXPECT_TRUE(contains(e.what(), "needs the StudyInstanceUID")) << e.what();
  }
  EXPECT_THROW(makeSecondaryCapture(testImage(), study, std::string(65, 'a')),
               SecondaryCaptureError);
  EXPECT_THROW(dicomwebStore("dicomweb://127.0.0.1:1/dicom-web", kCt5nStudy, {1, 2, 3}, {}),
               DicomwebError);
}

// ---- against Orthanc ----------------------------------------------------------------------------

class DicomwebOrthanc : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ct5nUploaded_ = false;
    if (!test::Orthanc::available()) return;
    try {
      orthanc_ = std::make_unique<test::Orthanc>();
    } catch (const std::exception& e) {
      startError_ = e.what();
    }
  }
  static void TearDownTestSuite() { orthanc_.reset(); }
  void SetUp() override {
    if (!test::Orthanc::available())
      LENSROOM_SKIP_OR_FAIL_IN_CI(
          "/usr/sbin/Orthanc or its DICOMweb plugin is not installed "
          "(Debian packages orthanc, orthanc-dicomweb)");
    ASSERT_TRUE(orthanc_ != nullptr) << startError_;
    if (!fs::exists(kCt5n)) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  }
  static test::Orthanc& pacs() { return *orthanc_; }
  static LoadOptions withCredentials() {
    LoadOptions o;
    o.dicomwebCredentials = {pacs().credential()};
    return o;
  }
  // CT5N uploaded once for the suite.
  static void uploadCt5n() {
    if (!ct5nUploaded_) pacs().uploadAll(kCt5n);
    ct5nUploaded_ = true;
  }

  static std::unique_ptr<test::Orthanc> orthanc_;
  static std::string startError_;
  static bool ct5nUploaded_;
};
std::unique_ptr<test::Orthanc> DicomwebOrthanc::orthanc_;
std::string DicomwebOrthanc::startError_;
bool DicomwebOrthanc::ct5nUploaded_ = false;

TEST_F(DicomwebOrthanc, Ct5nOverDicomwebEqualsTheFilesVoxelForVoxel) {
  const ScratchTmp tmp("ct5n");
  uploadCt5n();
  const LoadedVolume disk = loadVolume(kCt5n);
  const std::string study = pacs().dicomweb() + "/studies/" + kCt5nStudy;
  for (const std::string& url : {study + "/series/" + kCt5nSeries, study}) {
    SCOPED_TRACE(url);
    const LoadedVolume web = loadVolume(url, withCredentials());
    EXPECT_EQ(web.format, "dicomweb");
    expectSameVolume(web, disk);
    EXPECT_EQ(web.frames.at(0).dims, glm::ivec3(16, 16, 5));
    EXPECT_EQ(web.study.patientName, "Doe^Peter");
    EXPECT_EQ(web.peakBytes, disk.peakBytes);
    ASSERT_EQ(web.series.size(), 1u);
    EXPECT_TRUE(contains(web.series[0], kCt5nSeries)) << web.series[0];
    EXPECT_TRUE(contains(web.series[0], "5 instance(s)")) << web.series[0];
    EXPECT_EQ(tmp.leftovers(), 0u);
  }
}

TEST_F(DicomwebOrthanc, AStudyOfTwoSeriesChosenByUidOrIndexLikeOnDisk) {
  const ScratchTmp tmp("two-series");
  const fs::path dir = test::scratchDir("two-series-files");
  const std::vector<std::string> uids = {"1.2.826.0.1.3680043.2.1125.31",
                                         "1.2.826.0.1.3680043.2.1125.32"};
  for (std::size_t s = 0; s < uids.size(); ++s) {
    const std::vector<std::string> slices = writtenSlices(uids[s], 100 * static_cast<int>(s + 1));
    for (std::size_t i = 0; i < slices.size(); ++i) {
      const fs::path f = dir / fmt::format("s{}-{}", s, i);
      test::writeBytes(f, std::vector<unsigned char>(slices[i].begin(), slices[i].end()));
      pacs().upload(f);
    }
  }
  const std::string url = pacs().dicomweb() + "/studies/" + kWrittenStudy;
  for (std::size_t s = 0; s < uids.size(); ++s) {
    SCOPED_TRACE(uids[s]);
    LoadOptions byUid = withCredentials();
    byUid.seriesUid = uids[s];
    LoadOptions diskUid;
    diskUid.seriesUid = uids[s];
    const LoadedVolume disk = loadVolume(dir, diskUid);
    expectSameVolume(loadVolume(url, byUid), disk);
    expectSameVolume(loadVolume(url + "/series/" + uids[s], withCredentials()), disk);
    LoadOptions byIndex = withCredentials();
    byIndex.seriesIndex = static_cast<int>(s);
    LoadOptions diskIndex;
    diskIndex.seriesIndex = static_cast<int>(s);
    const LoadedVolume web = loadVolume(url, byIndex);
    expectSameVolume(web, loadVolume(dir, diskIndex));
    EXPECT_EQ(web.seriesUid, uids[s]);
    EXPECT_EQ(web.series.size(), 2u);
  }
  // No choice: the first, said in the notes as the disk loader says it.
  const LoadedVolume first = loadVolume(url, withCredentials());
  EXPECT_EQ(first.seriesUid, uids[0]);
  EXPECT_EQ(first.notes.back(),
            "2 series found; loaded series 0 (" + uids[0] + "); choose another by UID or index");
  const LoadedVolume firstOnDisk = loadVolume(dir);
  EXPECT_EQ(firstOnDisk.notes.front(), first.notes.back());
  // Listing only: nothing retrieved.
  LoadOptions list = withCredentials();
  list.listSeriesOnly = true;
  const LoadedVolume listed = loadVolume(url, list);
  EXPECT_TRUE(listed.frames.empty());
  ASSERT_EQ(listed.series.size(), 2u);
  EXPECT_TRUE(contains(listed.series[1], uids[1]));
  // Out of range, and a URL series that the options contradict.
  LoadOptions far = withCredentials();
  far.seriesIndex = 2;
  EXPECT_TRUE(contains(errorOf(url, far), "series index 2 out of range")) << errorOf(url, far);
  LoadOptions conflict = withCredentials();
  conflict.seriesUid = uids[1];
  EXPECT_TRUE(contains(errorOf(url + "/series/" + uids[0], conflict), "but the options ask for"));
  EXPECT_EQ(tmp.leftovers(), 0u);
  fs::remove_all(dir);
}

TEST_F(DicomwebOrthanc, AWrongPasswordIsAClearErrorThatDoesNotShowIt) {
  uploadCt5n();
  LoadOptions o;
  o.dicomwebCredentials = {
      {pacs().dicomweb(), test::Orthanc::kUser, "wrong-" + pacs().password(), ""}};
  const std::string url = pacs().dicomweb() + "/studies/" + kCt5nStudy;
  const std::string e = errorOf(url, o);
  EXPECT_EQ(e, url + ": " + pacs().hostPort() +
                   " refused the request (HTTP 401): check the DICOMweb credentials");
  EXPECT_FALSE(contains(e, pacs().password()));
  EXPECT_EQ(errorOf(url), e) << "no credentials at all";
  // In the URL instead of the configuration: refused before any request.
  const std::string inUrl = "dicomweb://lensroom:" + pacs().password() + "@" + pacs().hostPort() +
                            "/dicom-web/studies/" + kCt5nStudy;
  const std::string u = errorOf(inUrl, withCredentials());
  EXPECT_TRUE(contains(u, "put them in the DICOMweb credentials")) << u;
  EXPECT_FALSE(contains(u, pacs().password())) << u;
}

TEST_F(DicomwebOrthanc, AMissingStudyOrSeriesIsNamed) {
  uploadCt5n();
  const std::string missing = pacs().dicomweb() + "/studies/1.2.3.999";
  EXPECT_EQ(errorOf(missing, withCredentials()),
            missing + ": no such study 1.2.3.999 on " + pacs().hostPort());
  const std::string url = pacs().dicomweb() + "/studies/" + kCt5nStudy + "/series/1.2.3.998";
  const std::string e = errorOf(url, withCredentials());
  EXPECT_TRUE(e.starts_with(url + ": no such series 1.2.3.998 in study " + kCt5nStudy + " on " +
                            pacs().hostPort() + "; the study has: 0: " + kCt5nSeries))
      << e;
  LoadOptions o = withCredentials();
  o.seriesUid = "1.2.3.997";
  EXPECT_TRUE(contains(errorOf(pacs().dicomweb() + "/studies/" + kCt5nStudy, o),
                       "no such series 1.2.3.997 in study"));
  // A base where no DICOMweb service is.
  const std::string wrongBase = "dicomweb://" + pacs().hostPort() + "/nothing-here/studies/1.2.3";
  LoadOptions anywhere;
  anywhere.dicomwebCredentials = {
      {"dicomweb://" + pacs().hostPort(), test::Orthanc::kUser, pacs().password(), ""}};
  EXPECT_TRUE(contains(errorOf(wrongBase, anywhere), "no such study 1.2.3 on"));
}

TEST_F(DicomwebOrthanc, ADownloadOverTheMemoryBudgetIsStoppedWhileItDownloads) {
  const ScratchTmp tmp("budget");
  uploadCt5n();
  const std::string url = pacs().dicomweb() + "/studies/" + kCt5nStudy;
  // CT5N: five files of about 4 KB (20.5 KB as Orthanc sends them); 5 KiB of float samples.
  LoadOptions tight = withCredentials();
  tight.memoryBudgetBytes = 10000;
  const std::string e = errorOf(url, tight);
  EXPECT_TRUE(contains(e, "the series download is over the memory budget of 10000 bytes")) << e;
  EXPECT_TRUE(contains(e, "stopped after")) << e;
  EXPECT_EQ(tmp.leftovers(), 0u);
  // Room for the download: loads (the samples fit too).
  LoadOptions enough = withCredentials();
  enough.memoryBudgetBytes = 40000;
  EXPECT_EQ(loadVolume(url, enough).frames.at(0).dims, glm::ivec3(16, 16, 5));
}

TEST_F(DicomwebOrthanc, ASecondaryCaptureStoredIntoTheStudyIsFoundThereWithItsPixels) {
  uploadCt5n();
  const std::string studyUrl = pacs().dicomweb() + "/studies/" + kCt5nStudy;
  const LoadedVolume ct = loadVolume(studyUrl, withCredentials());
  const Image im = testImage();
  const SecondaryCapture sc = makeSecondaryCapture(im, ct.study, "Lensroom lens view");
  const std::string stored =
      dicomwebStore(pacs().dicomweb(), ct.study.studyInstanceUid, sc.bytes, {pacs().credential()});
  EXPECT_EQ(stored, sc.sopInstanceUid);

  // QIDO-RS lists the new series in the study.
  LoadOptions list = withCredentials();
  list.listSeriesOnly = true;
  const LoadedVolume listed = loadVolume(studyUrl, list);
  ASSERT_EQ(listed.series.size(), 2u);
  const std::string all = listed.series[0] + listed.series[1];
  EXPECT_TRUE(contains(all, sc.seriesInstanceUid + " (OT, \"Lensroom lens view\", 1 instance(s))"))
      << all;

  // Orthanc's own view of it.
  const test::PacsReply lookup = pacs().post("/tools/lookup", sc.sopInstanceUid);
  ASSERT_EQ(lookup.status, 200) << lookup.body;
  const auto found = nlohmann::json::parse(lookup.body);
  ASSERT_EQ(found.size(), 1u) << lookup.body;
  const std::string id = found[0].at("ID").get<std::string>();
  const test::PacsReply tags = pacs().get("/instances/" + id + "/simplified-tags");
  ASSERT_EQ(tags.status, 200);
  const auto t = nlohmann::json::parse(tags.body);
  EXPECT_EQ(t.at("StudyInstanceUID").get<std::string>(), kCt5nStudy);
  EXPECT_EQ(t.at("SOPClassUID").get<std::string>(), "1.2.840.10008.5.1.4.1.1.7");
  EXPECT_EQ(t.at("Modality").get<std::string>(), "OT");
  EXPECT_EQ(t.at("PatientID").get<std::string>(), "98890234");
  // The stored file, as Orthanc gives it back: the same pixels and attributes.
  const test::PacsReply file = pacs().get("/instances/" + id + "/file");
  ASSERT_EQ(file.status, 200);
  expectCaptureOf(file.body, im, ct.study, sc, "Lensroom lens view");

  // Refusals: into another study (Orthanc's failure reason), with a wrong password.
  try {
    dicomwebStore(pacs().dicomweb(), "1.2.3.4", makeSecondaryCapture(im, ct.study, "x").bytes,
                  {pacs().credential()});
    ADD_FAILURE() << "stored into another study";
  } catch (const DicomwebError& e) {
    EXPECT_TRUE(contains(e.what(), pacs().hostPort() + " refused to store the instance (HTTP 409): "
                                                       "failure reason 272 (0x0110"))
        << e.what();
  }
  const std::string wrong = "pw-" + pacs().password() + "-x";
  try {
    dicomwebStore(pacs().dicomweb(), kCt5nStudy, sc.bytes,
                  {{pacs().dicomweb(), test::Orthanc::kUser, wrong, ""}});
    ADD_FAILURE() << "stored with a wrong password";
  } catch (const DicomwebError& e) {
    EXPECT_TRUE(
        contains(e.what(), "refused the request (HTTP 401): check the DICOMweb credentials"))
        << e.what();
    EXPECT_FALSE(contains(e.what(), wrong));
  }
}
