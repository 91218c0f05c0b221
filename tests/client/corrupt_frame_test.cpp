// A frame that fails to decode is dropped and counted, never a crash, and the next good frame is
// shown. The real server never sends a broken frame, so a tiny libwebsockets server in the test
// speaks the protocol's hello/welcome over a real loopback socket and then sends a good frame,
// four broken ones (a truncated JPEG, a bit-flipped JPEG marker, a header that lies about the
// size, a bit-flipped frame magic) and a second good frame (fake_ws_server.h). The client runs in
// a window of its own under Xvfb.
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/app.h"
#include "protocol/frame_header.h"
#include "server/jpeg.h"
#include "tests/client/fake_ws_server.h"
#include "tests/client/xvfb_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

constexpr int kW = 32, kH = 24;
constexpr std::uint32_t kView = 1;
constexpr auto kWaitClient =
    20s;  // generous (a loaded 2-core machine); never asserted as a duration

// A frame message: the v1 header, then `jpeg` (the header describes `w` x `h`).
std::vector<std::uint8_t> frameMessage(std::uint64_t number, const std::vector<std::uint8_t>& jpeg,
                                       int w = kW, int h = kH) {
  protocol::FrameHeader hd;
  hd.viewId = kView;
  hd.flags = protocol::kFrameFullQuality;
  hd.frameNumber = number;
  hd.width = static_cast<std::uint16_t>(w);
  hd.height = static_cast<std::uint16_t>(h);
  hd.codec = protocol::Codec::Jpeg;
  hd.quality = 95;
  hd.payloadBytes = static_cast<std::uint32_t>(jpeg.size());
  std::vector<std::uint8_t> m;
  protocol::encodeFrameHeader(hd, m);
  m.insert(m.end(), jpeg.begin(), jpeg.end());
  return m;
}

Image pattern(bool inverted) {
  Image im(kW, kH);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      std::uint8_t* p = im.pixel(x, y);
      const int v = (x * 255) / (kW - 1);
      p[0] = static_cast<std::uint8_t>(inverted ? 255 - v : v);
      p[1] = static_cast<std::uint8_t>((y * 255) / (kH - 1));
      p[2] = static_cast<std::uint8_t>(inverted ? 40 : 200);
      p[3] = 255;
    }
  }
  return im;
}

// The welcome the fake server sends first: user "rad" with view kView.
FakeMessage welcome() {
  const json w = {
      {"type", "welcome"},
      {"protocol", 1},
      {"you", {{"id", "rad"}, {"name", "Radiologist"}, {"role", "radiologist"}, {"view", kView}}},
      {"views", {{{"id", 0}, {"name", "birdseye"}}, {{"id", kView}, {"name", "rad"}}}},
      {"state", {{"type", "state"}, {"users", json::array()}}}};
  return textMessage(w.dump());
}

TEST(ClientCorruptFrames, ABrokenFrameIsDroppedAndCountedAndTheNextGoodOneIsShown) {
  std::string why;
  if (!Xvfb::ensure(&why))
    LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  client::WindowOptions wo;
  wo.width = kW;
  wo.height = kH;
  auto window = client::Window::open(wo, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no client window: " + why);

  server::JpegEncoder enc;
  const std::vector<std::uint8_t> a = enc.encode(pattern(false), 95, false),
                                  b = enc.encode(pattern(true), 95, false);
  // Cut inside the entropy-coded data (after the SOS marker): a premature end of the image.
  std::vector<std::uint8_t> truncated(a.begin(), a.end() - 24);
  std::vector<std::uint8_t> badMarker = a;
  badMarker[1] ^= 0x10;  // SOI FF D8 -> FF C8: not a JPEG stream
  std::vector<std::uint8_t> badMagic = frameMessage(3, a);
  badMagic[0] ^= 0x01;
  const std::vector<FakeMessage> script = {
      welcome(),
      {true, frameMessage(1, a)},
      {true, frameMessage(2, truncated)},
      {true, badMagic},
      {true, frameMessage(4, badMarker)},
      {true, frameMessage(5, a, kW * 2, kH)},  // the header says 64x24, the JPEG is 32x24
      {true, frameMessage(6, b)},
  };
  FakeServer srv(script);
  ASSERT_GT(srv.port(), 0) << "the test's lws server did not listen";

  client::ClientOptions o;
  o.url = "ws://127.0.0.1:" + std::to_string(srv.port());
  o.token = "token-radiologist-0001";
  o.hud = false;
  client::ClientApp app(o, std::move(window));
  app.keepPixels(true);
  const auto end = std::chrono::steady_clock::now() + kWaitClient;
  while (std::chrono::steady_clock::now() < end &&
         app.session().framesReceived() + app.session().decodeFailures() < 6) {
    app.step();
    std::this_thread::sleep_for(5ms);
  }
  app.step();  // draws the newest frame
  EXPECT_EQ(app.session().framesReceived(), 2u) << "the two good frames";
  EXPECT_EQ(app.session().decodeFailures(), 4u) << "each broken frame dropped and counted";
  EXPECT_EQ(app.session().link(), client::Link::Connected) << app.session().linkText();
  EXPECT_EQ(srv.hellos(), 1) << "no reconnect: a broken frame is not a broken connection";
  const client::ViewFrame* f = app.session().frame(kView);
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->header.frameNumber, 6u) << "the good frame after the broken ones";
  // The window shows frame 6: its decoded texels drawn 1:1 (1: the 8-bit texture round trip).
  const Image want = server::decodeJpeg(b.data(), b.size());
  const std::vector<std::uint8_t> shown = app.lastPixels();
  ASSERT_EQ(shown.size(), want.rgba.size());
  int maxDiff = 0;
  for (std::size_t i = 0; i < shown.size(); ++i) {
    if (i % 4 != 3) maxDiff = std::max(maxDiff, std::abs(int(shown[i]) - int(want.rgba[i])));
  }
  EXPECT_LE(maxDiff, 1);
}

}  // namespace
}  // namespace lensroom::test
