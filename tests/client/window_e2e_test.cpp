// The client end to end under Xvfb: the real server on loopback (CPU reference renderer), a GLFW
// window of the client's own, and test code that plays a radiologist through the client's input
// layer (and a surgeon through a plain test connection for the room screen).
#include <cmath>
#include <thread>

#include <GLFW/glfw3.h>
#include <gtest/gtest.h>

#include "client/app.h"
#include "renderer/core/image.h"
#include "server/jpeg.h"
#include "tests/client/xvfb_util.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

using nlohmann::json;
using client::ClientApp;
using client::ClientOptions;

std::unique_ptr<client::Window> openWindow(int w, int h, std::string* why) {
  if (!Xvfb::ensure(why)) return nullptr;
  client::WindowOptions o;
  o.width = w;
  o.height = h;
  return client::Window::open(o, why);
}

ClientOptions optionsFor(int port, const std::string& token) {
  ClientOptions o;
  o.url = "ws://127.0.0.1:" + std::to_string(port);
  o.token = token;
  o.hud = false;
  return o;
}

// Steps the app until `pred` holds; false after `kWait` (never asserted as a duration).
template <typename P>
bool stepUntil(ClientApp& app, P pred) {
  const auto end = std::chrono::steady_clock::now() + kWait;
  while (std::chrono::steady_clock::now() < end) {
    app.step();
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

const client::ViewFrame* ownFrame(ClientApp& app) {
  const auto id = app.session().viewId("self");
  return id ? app.session().frame(*id) : nullptr;
}

Image toImage(const std::vector<std::uint8_t>& rgba, int w, int h) {
  Image im(w, h);
  im.rgba = rgba;
  for (std::size_t i = 3; i < im.rgba.size(); i += 4) im.rgba[i] = 255;
  return im;
}

int maxAbsDiff(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  int m = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) {
    if (i % 4 == 3) continue;  // alpha: the window's is 1, JPEG has none
    m = std::max(m, std::abs(int(a[i]) - int(b[i])));
  }
  return m;
}

json lensOf(server::RenderServer& srv, const std::string& id) {
  const json st = srv.inspect([](const server::Session& s) { return s.stateJson(0); });
  for (const auto& u : st["users"]) {
    if (u["id"] == id) return u["lens"];
  }
  return json();
}

TEST(ClientWindowE2E, WindowShowsTheServersFrameAndADragMovesTheLens) {
  std::string why;
  auto window = openWindow(64, 48, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  auto srv = startServer();
  ClientApp app(optionsFor(srv->port(), "token-radiologist-0001"), std::move(window));
  app.keepPixels(true);
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() == client::Link::Connected; }))
      << app.session().linkText();
  // No trace: the view settles as soon as input stops (a trace animates for seconds).
  const std::int64_t traceSeq = app.session().send({{"type", "trace"}, {"enabled", false}});
  ASSERT_GE(traceSeq, 0);
  auto settled = [&](std::int64_t seq) {
    const client::ViewFrame* f = ownFrame(app);
    return f && f->header.lastInputSeq >= seq && (f->header.flags & protocol::kFrameFullQuality) &&
           f->image.width == 64 && f->image.height == 48;
  };
  ASSERT_TRUE(stepUntil(app, [&] { return settled(traceSeq); })) << "no full-quality 64x48 frame";
  app.step();  // draw it
  const client::ViewFrame first = *ownFrame(app);
  const std::vector<std::uint8_t> shown = app.lastPixels();
  ASSERT_EQ(shown.size(), first.image.rgba.size());
  // Drawn 1:1 with nearest filtering: the window shows the decoded texels. 1: the 8-bit
  // texture -> float -> 8-bit framebuffer round trip may round one step.
  EXPECT_LE(maxAbsDiff(shown, first.image.rgba), 1);
  // And what the window shows is what the server rendered, within JPEG's loss (q95 4:4:4: the
  // server's own end-to-end test measures about 46 dB; 32 dB lets the lens edges ring, while a
  // wrong image is under 20 dB).
  {
    ReferenceRenderer reference;
    const FrameSnapshot snap = srv->inspect(
        [&](const server::Session& s) { return s.snapshot(first.header.viewId, first.header.sessionTimeUs); });
    const Image want = reference.render(snap, srv->renderSettings(true)).image;
    const ImageMetrics m = compareImages(toImage(shown, 64, 48), want);
    EXPECT_GT(m.rgb.psnr, 32.0) << "rmse " << m.rgb.rmse;
    RecordProperty("window_psnr_db", std::to_string(m.rgb.psnr));
  }

  // A user drags the lens 8 pixels to the right through the client's input layer.
  const client::InputContext ctx = app.context();
  const json before = lensOf(*srv, "rad");
  app.mouseButton(GLFW_MOUSE_BUTTON_LEFT, true, 0);
  app.mouseMove(20, 20, 0);
  app.mouseMove(28, 20, 0);
  app.mouseButton(GLFW_MOUSE_BUTTON_LEFT, false, 0);
  const std::int64_t before_seq = app.session().lastSeqSent();
  app.step();  // flushes the nudge
  const std::int64_t moveSeq = app.session().lastSeqSent();
  ASSERT_GT(moveSeq, before_seq) << "the drag sent nothing";
  ASSERT_TRUE(stepUntil(app, [&] { return settled(moveSeq); })) << "no frame includes the move";
  app.step();
  const json after = lensOf(*srv, "rad");
  // The lens moved 8 px * mm-per-pixel along the camera's right axis. 1e-6 mm: the server's
  // float round trip of the pose.
  const glm::dvec3 moved(after["position"][0].get<double>() - before["position"][0].get<double>(),
                         after["position"][1].get<double>() - before["position"][1].get<double>(),
                         after["position"][2].get<double>() - before["position"][2].get<double>());
  const glm::dvec3 want = ctx.cameraRight * (8 * ctx.mmPerPixel);
  EXPECT_NEAR(moved.x, want.x, 1e-6);
  EXPECT_NEAR(moved.y, want.y, 1e-6);
  EXPECT_NEAR(moved.z, want.z, 1e-6);
  const std::vector<std::uint8_t> next = app.lastPixels();
  EXPECT_LE(maxAbsDiff(next, ownFrame(app)->image.rgba), 1);  // as above
  // The next frame shows the lens elsewhere: some pixels change by far more than JPEG noise.
  EXPECT_GT(maxAbsDiff(next, shown), 40);
  EXPECT_GE(app.session().latencyMs(), 0.0) << "the echoed seq gave a latency";
  EXPECT_EQ(app.session().decodeFailures(), 0u);
}

TEST(ClientWindowE2E, ServerErrorsAreShownNotFatalAndReconnectRestoresTheSubscription) {
  std::string why;
  auto window = openWindow(48, 48, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  auto cfg = testConfig();
  auto srv = startServer(cfg);
  const int port = srv->port();
  ClientOptions o = optionsFor(port, "token-surgeon-00000001");
  o.hud = true;  // the error line is drawn
  ClientApp app(o, std::move(window));
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() == client::Link::Connected; }));
  // The surgeon's client acts on the radiologist's lens: refused, named, kept, and the client runs on.
  app.session().send({{"type", "lens_nudge"}, {"target", "rad"}, {"translate_mm", {0, 0, 1}}});
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().errorsReceived() > 0; }));
  EXPECT_NE(app.session().lastError().find("denied"), std::string::npos) << app.session().lastError();
  ASSERT_TRUE(stepUntil(app, [&] { return ownFrame(app) != nullptr; }));
  // The server goes away and comes back on the same port: the client reconnects by itself and its
  // subscription (its own view) brings frames again.
  srv->stop();
  srv.reset();
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() != client::Link::Connected; }));
  cfg.port = port;
  srv = startServer(cfg);
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().connects() >= 2 && ownFrame(app) != nullptr; }))
      << app.session().linkText();
}

TEST(ClientWindowE2E, RoomModeShowsOneTilePerConnectedUser) {
  std::string why;
  auto window = openWindow(240, 120, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  auto srv = startServer();
  auto sur = std::make_unique<TestClient>(srv->port());
  sur->hello("token-surgeon-00000001");
  ClientOptions o = optionsFor(srv->port(), "token-observer-0000001");
  o.room = true;
  ClientApp room(o, std::move(window));
  // The meeting-room screen runs as the observer; the radiologist is not connected yet.
  auto tilesAre = [&](std::vector<std::string> want) {
    if (room.roomUsers() != want) return false;
    for (const auto& id : want) {
      const auto v = room.session().viewId(id);
      if (!v || !room.session().frame(*v)) return false;
    }
    const auto b = room.session().viewId("birdseye");
    return b && room.session().frame(*b);
  };
  ASSERT_TRUE(stepUntil(room, [&] { return tilesAre({"sur"}); }));
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
  EXPECT_TRUE(stepUntil(room, [&] { return tilesAre({"rad", "sur"}); })) << "a joining user gets a tile";
  sur.reset();  // the surgeon leaves
  EXPECT_TRUE(stepUntil(room, [&] { return room.roomUsers() == std::vector<std::string>{"rad"}; }))
      << "a leaving user's tile goes";
}

}  // namespace
}  // namespace lensroom::test
