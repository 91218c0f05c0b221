#include "client/tracker.h"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <igtlMessageHeader.h>
#include <igtlPositionMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_header.h>
#include <igtl_position.h>
#include <igtl_transform.h>

#include "protocol/messages.h"

namespace lensroom::client {
namespace {

std::string stripComments(const std::string& text) {
  std::string out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    const auto hash = line.find('#');
    out += line.substr(0, hash) + "\n";
  }
  return out;
}

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f", s);
  return buf;
}

// The body sizes OpenIGTLink (version 1 headers) gives these types: TRANSFORM 12 float32;
// POSITION 3 float32 of position, then none, 3 (ox, oy, oz; w implied) or 4 of quaternion.
bool bodySizeAllowed(const std::string& type, std::size_t size) {
  if (type == "TRANSFORM") return size == IGTL_TRANSFORM_SIZE;
  return size == IGTL_POSITION_MESSAGE_POSITON_ONLY_SIZE ||
         size == IGTL_POSITION_MESSAGE_WITH_QUATERNION3_SIZE ||
         size == IGTL_POSITION_MESSAGE_DEFAULT_SIZE;
}

}  // namespace

TrackerPose Calibration::apply(const TrackerPose& p) const {
  TrackerPose out = p;
  out.position = glm::dvec3(sceneFromTracker * glm::dvec4(p.position, 1.0));
  const TrackerPose r = poseFromMatrix(sceneFromTracker);
  out.orientation = glm::normalize(r.orientation * p.orientation);
  return out;
}

std::optional<Calibration> parseCalibration(const std::string& text, std::string* why) {
  std::string t = stripComments(text);
  for (char& c : t) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(t);
  std::vector<double> v;
  std::string tok;
  while (in >> tok) {
    char* end = nullptr;
    const double d = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(d)) {
      if (why) *why = "calibration: not a finite number: " + tok;
      return std::nullopt;
    }
    v.push_back(d);
  }
  if (v.size() != 16) {
    if (why)
      *why = "calibration: expected 16 numbers (a 4x4 matrix, row major), found " +
             std::to_string(v.size());
    return std::nullopt;
  }
  Calibration c;
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 4; ++col)
      c.sceneFromTracker[col][r] = v[static_cast<std::size_t>(r * 4 + col)];
  }
  // The bottom row of a rigid (or affine) transform; anything else is a projective matrix.
  if (std::abs(v[12]) > 1e-9 || std::abs(v[13]) > 1e-9 || std::abs(v[14]) > 1e-9 ||
      std::abs(v[15] - 1) > 1e-9) {
    if (why) *why = "calibration: the bottom row must be 0 0 0 1";
    return std::nullopt;
  }
  const double det = glm::determinant(glm::dmat3(c.sceneFromTracker));
  // A reflection or a degenerate matrix has no rotation to give the lens.
  if (!(det > 1e-9)) {
    if (why) *why = "calibration: the 3x3 part must have a positive determinant";
    return std::nullopt;
  }
  return c;
}

std::optional<Calibration> loadCalibration(const std::string& path, std::string* why) {
  std::ifstream f(path);
  if (!f) {
    if (why) *why = "cannot read calibration file " + path;
    return std::nullopt;
  }
  std::stringstream ss;
  ss << f.rdbuf();
  return parseCalibration(ss.str(), why);
}

TrackerPose poseFromMatrix(const glm::dmat4& m) {
  TrackerPose p;
  p.position = glm::dvec3(m[3]);
  // Gram-Schmidt on the columns removes scale and the float rounding of a sent matrix.
  glm::dvec3 x = glm::dvec3(m[0]), y = glm::dvec3(m[1]);
  if (glm::length(x) < 1e-12 || glm::length(y) < 1e-12) return p;
  x = glm::normalize(x);
  y = y - glm::dot(y, x) * x;
  if (glm::length(y) < 1e-12) return p;
  y = glm::normalize(y);
  const glm::dvec3 z = glm::cross(x, y);
  p.orientation = glm::normalize(glm::quat_cast(glm::dmat3(x, y, z)));
  return p;
}

bool TrackingWatch::lost(TrackerClock::time_point now) const {
  if (!last) return true;
  return std::chrono::duration<double>(now - *last).count() > timeoutS;
}

std::string TrackingWatch::describe(TrackerClock::time_point now) const {
  if (!last) return "TRACKING LOST (no pose yet)";
  if (!lost(now)) return "tracking";
  return "TRACKING LOST (no pose for " +
         seconds(std::chrono::duration<double>(now - *last).count()) + " s)";
}

// ---- OpenIGTLink ---------------------------------------------------------------------------

IgtlTracker::IgtlTracker(std::string host, int port, Calibration calibration, double timeoutS,
                         std::string device)
    : host_(std::move(host)), port_(port), calibration_(calibration), device_(std::move(device)) {
  watch_.timeoutS = timeoutS;
  thread_ = std::thread([this] { run(); });
}

IgtlTracker::~IgtlTracker() {
  stop_ = true;
  thread_.join();
}

bool IgtlTracker::readSome(int fd, void* data, std::size_t n) {
  auto* p = static_cast<std::uint8_t*>(data);
  std::size_t got = 0;
  while (got < n) {
    if (stop_) return false;
    pollfd pfd{fd, POLLIN, 0};
    const int r = ::poll(&pfd, 1, 100);  // wake every 100 ms to notice stop_
    if (r < 0) return false;
    if (r == 0) continue;
    const ssize_t k = ::recv(fd, p + got, n - got, 0);
    if (k <= 0) return false;
    got += static_cast<std::size_t>(k);
  }
  return true;
}

std::uint64_t igtlBodyBytes(const std::uint8_t* header) {
  igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
  h->InitPack();
  std::memcpy(h->GetPackPointer(), header, kIgtlHeaderBytes);
  h->Unpack();
  return h->GetBodySizeToRead();
}

IgtlMessage decodeIgtlMessage(const std::uint8_t* head, const std::uint8_t* body,
                              std::size_t bodySize, const std::string& device) {
  static_assert(kIgtlHeaderBytes == IGTL_HEADER_SIZE);
  IgtlMessage out;
  igtl::MessageHeader::Pointer header = igtl::MessageHeader::New();
  header->InitPack();
  std::memcpy(header->GetPackPointer(), head, kIgtlHeaderBytes);
  header->Unpack();
  const std::string type = header->GetDeviceType();
  const std::string name = header->GetDeviceName();
  if (!((type == "TRANSFORM" || type == "POSITION") && (device.empty() || device == name)))
    return out;
  if (static_cast<std::uint64_t>(header->GetBodySizeToRead()) != bodySize) {
    out.dropped = type + " whose body is not the size its header announces";
    return out;
  }
  // libOpenIGTLink unpacks as many bytes as the type implies, whatever the header says: any
  // other body size reads and writes past its buffer, so such a message is not unpacked.
  if (!bodySizeAllowed(type, bodySize)) {
    out.dropped = type + " with a body of " + std::to_string(bodySize) +
                  " bytes (the specification allows " +
                  (type == "TRANSFORM" ? "48" : "12, 24 or 28") + ")";
    return out;
  }
  unsigned int sec = 0, frac = 0;
  header->GetTimeStamp(&sec, &frac);
  const std::int64_t deviceUs =
      static_cast<std::int64_t>(sec) * 1000000 +
      static_cast<std::int64_t>(static_cast<double>(frac) / 4294967296.0 * 1e6);
  std::optional<TrackerPose> pose;
  std::string why = "CRC mismatch";
  if (type == "TRANSFORM") {
    igtl::TransformMessage::Pointer t = igtl::TransformMessage::New();
    t->SetMessageHeader(header);
    t->AllocatePack();
    std::memcpy(t->GetPackBodyPointer(), body, bodySize);
    if (t->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) {
      igtl::Matrix4x4 m;
      t->GetMatrix(m);
      glm::dmat4 g(1.0);
      bool finite = true;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 4; ++c) {
          g[c][r] = m[r][c];
          finite = finite && std::isfinite(m[r][c]);
        }
      }
      // poseFromMatrix() gives a degenerate rotation the identity: that is no tracked pose.
      const double x = glm::length(glm::dvec3(g[0])), y = glm::length(glm::dvec3(g[1]));
      if (!finite) {
        why = "TRANSFORM with a non-finite number";
      } else if (!(x > 1e-6 && y > 1e-6 &&
                   glm::length(glm::cross(glm::dvec3(g[0]), glm::dvec3(g[1]))) > 1e-6 * x * y)) {
        why = "TRANSFORM whose rotation is degenerate";
      } else {
        pose = poseFromMatrix(g);
      }
    }
  } else {
    igtl::PositionMessage::Pointer p = igtl::PositionMessage::New();
    p->SetMessageHeader(header);
    p->AllocatePack();
    std::memcpy(p->GetPackBodyPointer(), body, bodySize);
    if (p->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) {
      float pos[3], q[4];  // OpenIGTLink's quaternion order: ox, oy, oz, w
      p->GetPosition(pos);
      p->GetQuaternion(q);
      TrackerPose tp;
      tp.position = glm::dvec3(pos[0], pos[1], pos[2]);
      const glm::dquat qq(q[3], q[0], q[1], q[2]);
      const double len = glm::length(qq);
      if (!std::isfinite(len) || !std::isfinite(tp.position.x) || !std::isfinite(tp.position.y) ||
          !std::isfinite(tp.position.z)) {
        why = "POSITION with a non-finite number";
      } else if (bodySize == IGTL_POSITION_MESSAGE_DEFAULT_SIZE &&
                 std::abs(len - 1.0) > protocol::kQuaternionTolerance) {
        why = "POSITION whose quaternion is not unit length";
      } else {
        // Position-only messages (12 bytes) unpack to the identity; 24 bytes imply w.
        tp.orientation = qq / len;
        pose = tp;
      }
    }
  }
  if (pose) {
    pose->deviceTimeUs = deviceUs;
    out.pose = pose;
  } else {
    out.dropped = why;
  }
  return out;
}

void IgtlTracker::run() {
  while (!stop_) {
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* res = nullptr;
    int fd = -1;
    if (::getaddrinfo(host_.c_str(), std::to_string(port_).c_str(), &hints, &res) == 0) {
      for (addrinfo* a = res; a && fd < 0; a = a->ai_next) {
        fd = ::socket(a->ai_family, a->ai_socktype, a->ai_protocol);
        if (fd >= 0 && ::connect(fd, a->ai_addr, a->ai_addrlen) != 0) {
          ::close(fd);
          fd = -1;
        }
      }
      ::freeaddrinfo(res);
    }
    if (fd < 0) {
      for (int i = 0; i < 10 && !stop_; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      connected_ = true;
    }
    for (;;) {
      std::uint8_t head[kIgtlHeaderBytes];
      if (!readSome(fd, head, sizeof(head))) break;
      const std::uint64_t bodySize = igtlBodyBytes(head);
      // A body beyond any pose message is a broken stream (or an image we do not want).
      if (bodySize > (64u << 20)) break;
      std::vector<std::uint8_t> body(static_cast<std::size_t>(bodySize));
      if (!readSome(fd, body.data(), body.size())) break;
      const IgtlMessage m = decodeIgtlMessage(head, body.data(), body.size(), device_);
      if (m.pose) {
        ++received_;
        std::lock_guard<std::mutex> lock(mutex_);
        newest_ = calibration_.apply(*m.pose);
        watch_.last = TrackerClock::now();
      } else if (m.dropped) {
        drop(*m.dropped);
      }
    }
    ::close(fd);
    std::lock_guard<std::mutex> lock(mutex_);
    connected_ = false;
  }
}

void IgtlTracker::drop(const std::string& why) {
  const std::uint64_t n = ++rejected_;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    lastDrop_ = why;
  }
  // A broken sender repeats itself at its frame rate: the first few drops, then every 1000th.
  if (n <= 10 || n % 1000 == 0) {
    std::fprintf(stderr, "lensroom-client: tracker message dropped (%llu so far): %s\n",
                 static_cast<unsigned long long>(n), why.c_str());
  }
}

std::string IgtlTracker::lastDrop() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return lastDrop_;
}

std::optional<TrackerPose> IgtlTracker::poll(TrackerClock::time_point) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto p = newest_;
  newest_.reset();
  return p;
}

std::string IgtlTracker::status(TrackerClock::time_point now) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string src = "igtl " + host_ + ":" + std::to_string(port_);
  const std::uint64_t dropped = rejected_.load();
  const std::string drops =
      dropped ? " (" + std::to_string(dropped) + " bad messages dropped)" : "";
  if (!connected_) return src + ": TRACKING LOST (not connected)" + drops;
  return src + ": " + watch_.describe(now) + drops;
}

bool IgtlTracker::lost(TrackerClock::time_point now) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !connected_ || watch_.lost(now);
}

// ---- pose file ----------------------------------------------------------------------------

std::optional<std::vector<RecordedPose>> parsePoseFile(const std::string& text, std::string* why) {
  std::vector<RecordedPose> out;
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    line = line.substr(0, line.find('#'));
    std::istringstream ls(line);
    std::vector<double> v;
    std::string tok;
    bool bad = false;
    while (ls >> tok) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      bad = bad || end == tok.c_str() || *end != '\0' || !std::isfinite(d);
      v.push_back(d);
    }
    if (v.empty() && !bad) continue;
    auto fail = [&](const std::string& w) -> std::optional<std::vector<RecordedPose>> {
      if (why) *why = "pose file line " + std::to_string(n) + ": " + w;
      return std::nullopt;
    };
    if (bad) return fail("not a finite number");
    if (v.size() != 8)
      return fail("expected 8 numbers (t_s x y z qw qx qy qz), found " + std::to_string(v.size()));
    RecordedPose p;
    p.timeS = v[0];
    if (p.timeS < 0 || (!out.empty() && p.timeS < out.back().timeS))
      return fail("times must be >= 0 and non-decreasing");
    p.pose.position = {v[1], v[2], v[3]};
    const glm::dquat q(v[4], v[5], v[6], v[7]);
    // The protocol's unit-quaternion tolerance.
    if (std::abs(glm::length(q) - 1.0) > 1e-3) return fail("the quaternion is not unit length");
    p.pose.orientation = glm::normalize(q);
    p.pose.deviceTimeUs = static_cast<std::int64_t>(std::llround(p.timeS * 1e6));
    out.push_back(p);
  }
  if (out.empty()) {
    if (why) *why = "pose file: no poses";
    return std::nullopt;
  }
  return out;
}

PoseFileTracker::PoseFileTracker(std::vector<RecordedPose> poses, Calibration calibration,
                                 double timeoutS)
    : poses_(std::move(poses)), calibration_(calibration) {
  watch_.timeoutS = timeoutS;
  // One loop lasts to the last pose plus a step (the mean step, or a second for a single pose).
  const double last = poses_.empty() ? 0.0 : poses_.back().timeS;
  loopS_ = last + (poses_.size() > 1 ? last / static_cast<double>(poses_.size() - 1) : 1.0);
  if (loopS_ <= 0) loopS_ = 1.0;
}

std::optional<TrackerPose> PoseFileTracker::poll(TrackerClock::time_point now) {
  if (poses_.empty()) return std::nullopt;
  if (!start_) start_ = now;
  const double t = std::chrono::duration<double>(now - *start_).count();
  std::optional<TrackerPose> newest;
  for (;;) {
    const double at = loop_ * loopS_ + poses_[next_].timeS;
    if (at > t) break;
    newest = poses_[next_].pose;
    watch_.last = *start_ + std::chrono::duration_cast<TrackerClock::duration>(
                                std::chrono::duration<double>(at));
    if (++next_ == poses_.size()) {
      next_ = 0;
      ++loop_;
    }
  }
  if (!newest) return std::nullopt;
  return calibration_.apply(*newest);
}

std::string PoseFileTracker::status(TrackerClock::time_point now) const {
  return "pose file: " + watch_.describe(now);
}
bool PoseFileTracker::lost(TrackerClock::time_point now) const {
  return watch_.lost(now);
}

}  // namespace lensroom::client
