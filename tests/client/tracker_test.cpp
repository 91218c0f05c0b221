// Tracker input: calibration, pose files, lost tracking, and an OpenIGTLink sender in the test
// (playing a navigation system such as PLUS) driving a radiologist's lens on a real server.
//
// The malformed-message test checks memory safety too: run it under valgrind after a change to
// the tracker's reader (no invalid read or write may show in the tracker thread):
//   valgrind --error-exitcode=1 build/release/tests/tracker_test --gtest_filter='*Malformed*'
// valgrind 3.19 stops at the RDTSCP that libhwy (OpenImageIO -> libjxl) runs when it is loaded;
// nothing here calls libhwy, so for that run LD_LIBRARY_PATH may point at a stand-in
// libhwy.so.1 that defines its symbols (version HWY_0) as empty functions.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <thread>

#include <gtest/gtest.h>

#include <igtlOSUtil.h>
#include <igtlPositionMessage.h>
#include <igtlServerSocket.h>
#include <igtlTransformMessage.h>
#include <igtl_header.h>
#include <igtl_util.h>
#include "tests/server/ws_test_util.h"

#include "client/app.h"
#include "client/tracker.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

namespace lensroom::client {
namespace {

using namespace std::chrono_literals;

TEST(ClientTracker, CalibrationMapsTrackerSpaceIntoTheScene) {
  // 90 degrees about z, then 10 mm along x.
  auto c = parseCalibration("# scene from tracker\n0 -1 0 10\n1 0 0 0\n0 0 1 0\n0 0 0 1\n");
  ASSERT_TRUE(c);
  TrackerPose p;
  p.position = {1, 2, 3};
  const TrackerPose s = c->apply(p);
  // 1e-12: double rounding of the matrix products.
  EXPECT_NEAR(s.position.x, 10 - 2, 1e-12);
  EXPECT_NEAR(s.position.y, 1, 1e-12);
  EXPECT_NEAR(s.position.z, 3, 1e-12);
  const glm::dvec3 xAxis = s.orientation * glm::dvec3(1, 0, 0);
  EXPECT_NEAR(xAxis.y, 1.0, 1e-12);
  std::string why;
  EXPECT_FALSE(parseCalibration("1 0 0", &why));
  EXPECT_NE(why.find("16"), std::string::npos);
  EXPECT_FALSE(parseCalibration("1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1", &why))
      << "projective bottom row";
  EXPECT_FALSE(parseCalibration("-1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1", &why)) << "a reflection";
  EXPECT_FALSE(parseCalibration("1 0 0 nan 0 1 0 0 0 0 1 0 0 0 0 1", &why));
}

TEST(ClientTracker, MatrixToPoseRemovesScaleAndFloatNoise) {
  glm::dmat4 m(1.0);
  m[0] = glm::dvec4(2.0, 1e-7, 0, 0);  // scaled x axis with float noise
  m[3] = glm::dvec4(4, 5, 6, 1);
  const TrackerPose p = poseFromMatrix(m);
  EXPECT_NEAR(glm::length(p.orientation), 1.0, 1e-12);
  EXPECT_EQ(p.position, glm::dvec3(4, 5, 6));
}

TEST(ClientTracker, PoseFileParsesAndRefusesMistakes) {
  auto poses =
      parsePoseFile("# t x y z qw qx qy qz\n0 0 0 0 1 0 0 0\n0.5 1 2 3 0.7071068 0 0.7071068 0\n");
  ASSERT_TRUE(poses);
  ASSERT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[1].pose.position, glm::dvec3(1, 2, 3));
  EXPECT_EQ((*poses)[1].pose.deviceTimeUs, 500000);
  std::string why;
  EXPECT_FALSE(parsePoseFile("0 0 0 0 2 0 0 0\n", &why)) << "not a unit quaternion";
  EXPECT_FALSE(parsePoseFile("1 0 0 0 1 0 0 0\n0 0 0 0 1 0 0 0\n", &why)) << "time going back";
  EXPECT_NE(why.find("line 2"), std::string::npos);
  EXPECT_FALSE(parsePoseFile("0 0 0 0 1 0 0\n", &why));
  EXPECT_FALSE(parsePoseFile("# nothing\n", &why));
}

TEST(ClientTracker, PoseFilePlaysBackByTimeAndAGapShowsAsLostTracking) {
  // Two poses 0.1 s apart, then a 2 s gap (the tracker lost the marker when recording).
  auto poses = parsePoseFile("0 0 0 0 1 0 0 0\n0.1 1 0 0 1 0 0 0\n2.1 2 0 0 1 0 0 0\n");
  ASSERT_TRUE(poses);
  PoseFileTracker t(*poses, Calibration{}, 0.5);
  const auto t0 = TrackerClock::now();  // the test's own clock: poll() takes the time given
  auto p = t.poll(t0);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->position.x, 0);
  EXPECT_FALSE(t.lost(t0));
  EXPECT_FALSE(t.poll(t0 + 50ms)) << "nothing new before 0.1 s";
  p = t.poll(t0 + 150ms);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->position.x, 1);
  EXPECT_TRUE(t.lost(t0 + 1200ms)) << "1.1 s without a pose, timeout 0.5 s";
  EXPECT_NE(t.status(t0 + 1200ms).find("LOST"), std::string::npos);
  p = t.poll(t0 + 2200ms);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->position.x, 2);
  EXPECT_FALSE(t.lost(t0 + 2200ms));
}

TEST(ClientTracker, WatchReportsLostWithoutAnyPose) {
  TrackingWatch w;
  const auto now = TrackerClock::now();
  EXPECT_TRUE(w.lost(now));
  w.last = now;
  EXPECT_FALSE(w.lost(now + 100ms));
  EXPECT_TRUE(w.lost(now + 600ms));
}

// A raw OpenIGTLink message as a sender puts it on the wire: the 58-byte header, whose body size
// and CRC (crc64 over the body, as libOpenIGTLink computes it) are whatever the test says, then
// the body.
std::vector<std::uint8_t> igtlMessage(const char* type, const std::vector<std::uint8_t>& body,
                                      std::size_t claimedBodySize) {
  igtl_header h{};
  h.version = IGTL_HEADER_VERSION;
  std::memcpy(h.name, type, std::strlen(type));  // names are NUL-padded, not terminated
  std::memcpy(h.device_name, "Stylus", 6);
  h.body_size = claimedBodySize;
  h.crc = crc64(const_cast<unsigned char*>(body.data()), body.size(), 0);
  igtl_header_convert_byte_order(&h);
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(&h);
  std::vector<std::uint8_t> m(bytes, bytes + IGTL_HEADER_SIZE);
  for (std::uint8_t b : body) m.push_back(b);
  return m;
}
std::vector<std::uint8_t> igtlMessage(const char* type, const std::vector<std::uint8_t>& body) {
  return igtlMessage(type, body, body.size());
}

// Big-endian float32s (OpenIGTLink's byte order).
std::vector<std::uint8_t> beFloats(std::initializer_list<float> v) {
  std::vector<std::uint8_t> out;
  for (float f : v) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<std::uint8_t>(u >> s));
  }
  return out;
}

// TRANSFORM's body: the 3x4 upper part of the matrix, column by column.
std::vector<std::uint8_t> transformBody(float x, float y, float z, float r00 = 1) {
  return beFloats({r00, 0, 0, 0, 1, 0, 0, 0, 1, x, y, z});
}

// A loopback TCP listener that plays the OpenIGTLink server: one accepted connection.
class RawIgtlSender {
 public:
  RawIgtlSender() {
    listen_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof(a);
    if (::bind(listen_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
        ::listen(listen_, 1) == 0 &&
        ::getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
      port_ = ntohs(a.sin_port);
    }
  }
  ~RawIgtlSender() {
    if (conn_ >= 0) ::close(conn_);
    ::close(listen_);
  }
  int port() const { return port_; }
  bool accept() {
    conn_ = ::accept(listen_, nullptr, nullptr);
    return conn_ >= 0;
  }
  bool send(const std::vector<std::uint8_t>& m) {
    return ::send(conn_, m.data(), m.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(m.size());
  }

 private:
  int listen_ = -1, conn_ = -1, port_ = 0;
};

TEST(ClientTracker, MalformedOpenIgtLinkMessagesAreDroppedAndCountedAndNoPoseComesOfThem) {
  RawIgtlSender sender;
  ASSERT_GT(sender.port(), 0);
  IgtlTracker tracker("127.0.0.1", sender.port(), Calibration{}, 0.5);
  ASSERT_TRUE(sender.accept());
  const float nan = std::numeric_limits<float>::quiet_NaN(),
              inf = std::numeric_limits<float>::infinity();
  const std::vector<std::vector<std::uint8_t>> bad = {
      // Body sizes the specification does not allow (with CRCs that match what was sent).
      igtlMessage("TRANSFORM", beFloats({7, 7})),
      igtlMessage("POSITION", beFloats({7})),
      igtlMessage("POSITION", beFloats({7, 7, 7, 7})),
      igtlMessage("TRANSFORM", beFloats({7, 7, 7, 7, 7, 7, 7, 7, 7, 7, 7, 7, 7})),
      // The right sizes, numbers that are no pose.
      igtlMessage("TRANSFORM", transformBody(nan, 0, 0)),
      igtlMessage("TRANSFORM", transformBody(0, 0, 0, inf)),
      igtlMessage("TRANSFORM", transformBody(0, 0, 0, 0)),  // a rotation with a zero column
      igtlMessage("POSITION", beFloats({inf, 0, 0})),
      igtlMessage("POSITION", beFloats({1, 2, 3, 0, 0, 0, nan})),
      igtlMessage("POSITION", beFloats({1, 2, 3, 0, 0, 0, 0})),  // a zero quaternion
      // A CRC that does not match the body.
      [] {
        auto m = igtlMessage("TRANSFORM", transformBody(7, 7, 7));
        m.back() ^= 1;
        return m;
      }(),
  };
  for (const auto& m : bad) ASSERT_TRUE(sender.send(m));
  // Other types are skipped whole, whatever their size (an image or a status).
  ASSERT_TRUE(sender.send(igtlMessage("STATUS", std::vector<std::uint8_t>(30, 0))));
  ASSERT_TRUE(sender.send(igtlMessage("TRANSFORM", transformBody(4, 5, 6))));

  std::optional<TrackerPose> pose;
  const auto end = std::chrono::steady_clock::now() + test::kWait;
  while (!pose && std::chrono::steady_clock::now() < end) {
    pose = tracker.poll(TrackerClock::now());
    std::this_thread::sleep_for(5ms);
  }
  ASSERT_TRUE(pose) << "the valid TRANSFORM after the malformed ones did not arrive";
  EXPECT_EQ(pose->position, glm::dvec3(4, 5, 6)) << "the newest pose is the valid one";
  EXPECT_EQ(tracker.messagesReceived(), 1u) << "no pose from a malformed message";
  EXPECT_EQ(tracker.messagesRejected(), bad.size()) << "each malformed message counted";
  EXPECT_NE(tracker.status(TrackerClock::now())
                .find(std::to_string(bad.size()) + " bad messages dropped"),
            std::string::npos)
      << tracker.status(TrackerClock::now());

  // The stream stays in step: a POSITION after all that still arrives.
  ASSERT_TRUE(sender.send(igtlMessage("POSITION", beFloats({1, 2, 3}))));
  pose.reset();
  while (!pose && std::chrono::steady_clock::now() < end) {
    pose = tracker.poll(TrackerClock::now());
    std::this_thread::sleep_for(5ms);
  }
  ASSERT_TRUE(pose);
  EXPECT_EQ(pose->position, glm::dvec3(1, 2, 3));
  EXPECT_EQ(tracker.messagesReceived(), 2u);
}

TEST(ClientTrackerE2E, AnOpenIgtLinkSenderDrivesTheLens) {
  auto srv = test::startServer();
  const int igtlPort = test::freePort();
  igtl::ServerSocket::Pointer server = igtl::ServerSocket::New();
  ASSERT_EQ(server->CreateServer(igtlPort), 0);
  // Calibration: the tracker's origin sits 10 mm along the scene's x.
  const std::string cal = (test::artifactDir("igtl") / "calibration.txt").string();
  std::filesystem::create_directories(test::artifactDir("igtl"));
  std::ofstream(cal) << "1 0 0 10\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";

  ClientOptions o;
  o.url = "ws://127.0.0.1:" + std::to_string(srv->port());
  o.token = "token-radiologist-0001";
  o.tracker = "igtl://127.0.0.1:" + std::to_string(igtlPort);
  o.calibrationFile = cal;
  o.trackerTimeoutS = 0.3;
  ClientApp app(o, nullptr);  // headless: the tracker path needs no window

  igtl::ClientSocket::Pointer sock;
  const auto end = std::chrono::steady_clock::now() + test::kWait;
  while (!sock && std::chrono::steady_clock::now() < end) {
    app.step();
    sock = server->WaitForConnection(50);
  }
  ASSERT_TRUE(sock) << "the client's tracker did not connect";

  auto sendTransform = [&](float x, float y, float z) {
    igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
    m->SetDeviceName("Stylus");
    igtl::Matrix4x4 mat;
    igtl::IdentityMatrix(mat);
    mat[0][3] = x;
    mat[1][3] = y;
    mat[2][3] = z;
    m->SetMatrix(mat);
    m->Pack();
    sock->Send(m->GetPackPointer(), m->GetPackSize());
  };
  auto lensAt = [&](double x, double y, double z) {
    const auto st = srv->inspect([](const server::Session& s) { return s.stateJson(0); });
    for (const auto& u : st["users"]) {
      if (u["id"] != "rad") continue;
      const auto& p = u["lens"]["position"];
      // 1e-4 mm: the float matrix of OpenIGTLink.
      return std::abs(p[0].get<double>() - x) < 1e-4 && std::abs(p[1].get<double>() - y) < 1e-4 &&
             std::abs(p[2].get<double>() - z) < 1e-4;
    }
    return false;
  };
  bool reached = false;
  while (!reached && std::chrono::steady_clock::now() < end) {
    sendTransform(5, -3, 2);
    for (int i = 0; i < 10 && !reached; ++i) {
      app.step();
      reached = lensAt(15, -3, 2);
      std::this_thread::sleep_for(10ms);
    }
  }
  EXPECT_TRUE(reached) << "the lens did not reach the calibrated tracker pose";
  EXPECT_GT(app.trackerPosesSent(), 0u);

  // A POSITION message (position + quaternion, as navigation systems send it).
  reached = false;
  while (!reached && std::chrono::steady_clock::now() < end) {
    igtl::PositionMessage::Pointer m = igtl::PositionMessage::New();
    m->SetDeviceName("Stylus");
    m->SetPackType(igtl::PositionMessage::ALL);
    m->SetPosition(1.0f, 2.0f, 3.0f);
    m->SetQuaternion(0.0f, 0.0f, 0.0f, 1.0f);
    m->Pack();
    sock->Send(m->GetPackPointer(), m->GetPackSize());
    for (int i = 0; i < 10 && !reached; ++i) {
      app.step();
      reached = lensAt(11, 2, 3);
      std::this_thread::sleep_for(10ms);
    }
  }
  EXPECT_TRUE(reached) << "a POSITION message did not move the lens";

  // The sender stops: the client reports lost tracking instead of a silently frozen lens.
  bool lost = false;
  const auto lostEnd = std::chrono::steady_clock::now() + test::kWait;
  while (!lost && std::chrono::steady_clock::now() < lostEnd) {
    app.step();
    std::this_thread::sleep_for(20ms);
    lost = app.trackerStatus().find("LOST") != std::string::npos;
  }
  EXPECT_TRUE(lost) << app.trackerStatus();
  sock->CloseSocket();
}

}  // namespace
}  // namespace lensroom::client
