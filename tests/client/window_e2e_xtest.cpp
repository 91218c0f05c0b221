// The client end to end under Xvfb: the real server on loopback (CPU reference renderer), a GLFW
// window of the client's own, and test code that plays a radiologist through the client's input
// layer (and a surgeon through a plain test connection for the room screen).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <thread>

#include <GLFW/glfw3.h>
#include <gtest/gtest.h>

#include "client/app.h"
#include "client/outline.h"
#include "renderer/core/image.h"
#include "server/jpeg.h"
#include "server/png.h"
#include "tests/client/xvfb_util.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

// Xlib last: its macros (None, Bool, Status, ...) would break the headers above.
#include <X11/Xlib.h>
#include <X11/Xutil.h>
#undef None
#undef Bool
#undef Status

namespace lensroom::test {
namespace {

using client::ClientApp;
using client::ClientOptions;
using nlohmann::json;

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

// The own view's newest frame is at full quality, w x h, and includes input `seq`.
bool settledAt(ClientApp& app, std::int64_t seq, int w, int h) {
  const client::ViewFrame* f = ownFrame(app);
  return f && f->header.lastInputSeq >= seq && (f->header.flags & protocol::kFrameFullQuality) &&
         f->image.width == w && f->image.height == h;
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
  auto settled = [&](std::int64_t seq) { return settledAt(app, seq, 64, 48); };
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
    const FrameSnapshot snap = srv->inspect([&](const server::Session& s) {
      return s.snapshot(first.header.viewId, first.header.sessionTimeUs);
    });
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

// The screen itself, as anybody looking at it sees it: the X root window's pixels in the window's
// rectangle (RGBA rows from the top), read with XGetImage after XSync.
std::vector<std::uint8_t> rootScreenshot(int x, int y, int w, int h, std::string* why) {
  Display* d = XOpenDisplay(nullptr);
  if (!d) {
    *why = "XOpenDisplay failed";
    return {};
  }
  XSync(d, 0);
  XImage* im = XGetImage(d, DefaultRootWindow(d), x, y, static_cast<unsigned>(w),
                         static_cast<unsigned>(h), AllPlanes, ZPixmap);
  std::vector<std::uint8_t> out;
  if (im) {
    // Channel positions from the visual's masks (Xvfb -screen 0 WxHx24: 8 bits each).
    auto shiftOf = [](unsigned long m) {
      int s = 0;
      while (m && !(m & 1)) m >>= 1, ++s;
      return s;
    };
    const int rs = shiftOf(im->red_mask), gs = shiftOf(im->green_mask), bs = shiftOf(im->blue_mask);
    out.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        const unsigned long p = XGetPixel(im, i, j);
        std::uint8_t* o = &out[(static_cast<std::size_t>(j) * static_cast<std::size_t>(w) +
                                static_cast<std::size_t>(i)) *
                               4];
        o[0] = static_cast<std::uint8_t>((p & im->red_mask) >> rs);
        o[1] = static_cast<std::uint8_t>((p & im->green_mask) >> gs);
        o[2] = static_cast<std::uint8_t>((p & im->blue_mask) >> bs);
        o[3] = 255;
      }
    }
    XDestroyImage(im);
  } else {
    *why = "XGetImage of the root window failed";
  }
  XCloseDisplay(d);
  return out;
}

// Pixels under anything the client drew over the frame: each triangle's bounding box grown by one
// pixel (rasterisation of the HUD's edges and its text quads).
std::vector<bool> overlayMask(const std::vector<client::HudVertex>& tris, int w, int h) {
  std::vector<bool> mask(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), false);
  for (std::size_t t = 0; t + 2 < tris.size(); t += 3) {
    float x0 = tris[t].x, x1 = x0, y0 = tris[t].y, y1 = y0;
    for (std::size_t k = 1; k < 3; ++k) {
      x0 = std::min(x0, tris[t + k].x), x1 = std::max(x1, tris[t + k].x);
      y0 = std::min(y0, tris[t + k].y), y1 = std::max(y1, tris[t + k].y);
    }
    const int i0 = std::max(0, static_cast<int>(std::floor(x0)) - 1),
              i1 = std::min(w - 1, static_cast<int>(std::ceil(x1)) + 1);
    const int j0 = std::max(0, static_cast<int>(std::floor(y0)) - 1),
              j1 = std::min(h - 1, static_cast<int>(std::ceil(y1)) + 1);
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i)
        mask[static_cast<std::size_t>(j) * static_cast<std::size_t>(w) +
             static_cast<std::size_t>(i)] = true;
    }
  }
  return mask;
}

TEST(ClientWindowE2E, TheXScreenShowsTheServersFrameOutsideTheHud) {
  // The window as a user sees it, HUD on: the X root window's pixels are the decoded frame the
  // server sent wherever the HUD is not, and the server's rendering within JPEG loss.
  constexpr int kW = 160, kH = 120;
  std::string why;
  auto window = openWindow(kW, kH, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  GLFWwindow* handle = window->handle();
  auto srv = startServer();
  ClientOptions o = optionsFor(srv->port(), "token-radiologist-0001");
  o.hud = true;
  ClientApp app(o, std::move(window));
  app.keepPixels(true);
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() == client::Link::Connected; }))
      << app.session().linkText();
  const std::int64_t seq = app.session().send({{"type", "trace"}, {"enabled", false}});
  ASSERT_TRUE(stepUntil(app, [&] { return settledAt(app, seq, kW, kH); }))
      << "no full-quality frame of the window's size";
  // Two draws: the second swap leaves the frame on screen whichever buffer was shown before.
  app.step();
  app.step();
  const client::ViewFrame frame = *ownFrame(app);
  int wx = 0, wy = 0;
  glfwGetWindowPos(handle, &wx, &wy);  // +0+0 without a window manager
  const std::vector<std::uint8_t> screen = rootScreenshot(wx, wy, kW, kH, &why);
  ASSERT_EQ(screen.size(), frame.image.rgba.size()) << why;
  const std::vector<bool> mask = overlayMask(app.lastOverlay(), kW, kH);
  const std::size_t masked = static_cast<std::size_t>(std::count(mask.begin(), mask.end(), true));
  // The HUD covers text lines and the pie, not the picture: most pixels are compared.
  ASSERT_LT(masked, mask.size() * 6 / 10) << "the HUD mask leaves too little to compare";
  ASSERT_GT(masked, 0u) << "no HUD drawn";

  ReferenceRenderer reference;
  const FrameSnapshot snap = srv->inspect([&](const server::Session& s) {
    return s.snapshot(frame.header.viewId, frame.header.sessionTimeUs);
  });
  const Image want = reference.render(snap, srv->renderSettings(true)).image;
  int maxToFrame = 0, hudDiffers = 0;
  double sq = 0;
  for (std::size_t p = 0; p < mask.size(); ++p) {
    for (std::size_t c = 0; c < 3; ++c) {
      const int s = screen[p * 4 + c], f = frame.image.rgba[p * 4 + c], r = want.rgba[p * 4 + c];
      if (mask[p]) {
        hudDiffers += s != f;
        continue;
      }
      maxToFrame = std::max(maxToFrame, std::abs(s - f));
      sq += double(s - r) * double(s - r);
    }
  }
  // 1: the 8-bit texture -> float -> 8-bit framebuffer round trip of a 1:1 nearest-filtered draw.
  EXPECT_LE(maxToFrame, 1) << "the screen is not the decoded frame outside the HUD";
  // JPEG q95 4:4:4 against the reference: about 46 dB in the server's own test; 32 dB lets the
  // lens edges ring, a wrong image is under 20 dB.
  const double mse = sq / (3.0 * double(mask.size() - masked));
  const double psnr = mse > 0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : 99.0;
  EXPECT_GT(psnr, 32.0);
  RecordProperty("screen_psnr_db", std::to_string(psnr));
  std::cout << "X root screenshot " << kW << "x" << kH << " at +" << wx << "+" << wy
            << ": HUD mask " << masked << " px; outside it max |screen - decoded frame| "
            << maxToFrame << ", PSNR to the reference " << psnr << " dB; " << hudDiffers
            << " HUD channel values differ from the frame under the mask" << std::endl;
  // And the screenshot is the screen, HUD included: under the mask the HUD's pixels show.
  EXPECT_GT(hudDiffers, 50) << "the HUD is not on the screen";
}

json userOf(server::RenderServer& srv, const std::string& id) {
  const json st = srv.inspect([](const server::Session& s) { return s.stateJson(0); });
  for (const auto& u : st["users"]) {
    if (u["id"] == id) return u;
  }
  return json();
}

TEST(ClientWindowE2E, AKeyAndTheWheelReachTheServerAndAResizeResizesTheViewport) {
  std::string why;
  auto window = openWindow(64, 48, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  GLFWwindow* handle = window->handle();
  auto srv = startServer();
  ClientApp app(optionsFor(srv->port(), "token-radiologist-0001"), std::move(window));
  app.keepPixels(true);
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() == client::Link::Connected; }))
      << app.session().linkText();
  const std::int64_t traceSeq = app.session().send({{"type", "trace"}, {"enabled", false}});
  auto settled = [&](std::int64_t seq) { return settledAt(app, seq, 64, 48); };
  ASSERT_TRUE(stepUntil(app, [&] { return settled(traceSeq); }));
  // The state that the key acts on must have reached the client (the key maps the current mode).
  ASSERT_TRUE(stepUntil(app, [&] { return app.context().focusMode == "volume"; }));
  const std::vector<std::uint8_t> before = ownFrame(app)->image.rgba;
  const std::string modeBefore = userOf(*srv, "rad")["regions"]["focus"]["mode"];

  // A user presses M (next focus mode) through the client's input layer.
  app.key(GLFW_KEY_M, 0);
  const std::int64_t keySeq = app.session().lastSeqSent();
  ASSERT_GT(keySeq, traceSeq) << "the key sent nothing";
  ASSERT_TRUE(stepUntil(app, [&] { return settled(keySeq); })) << "no frame includes the key";
  EXPECT_EQ(modeBefore, "volume");
  EXPECT_EQ(userOf(*srv, "rad")["regions"]["focus"]["mode"], "slice") << "m: the next focus mode";
  EXPECT_GT(maxAbsDiff(ownFrame(app)->image.rgba, before), 40)
      << "the frame after the key shows the slice";

  // Three wheel notches through the input layer move the lens 3 x 2 mm along its own axis.
  const json lensBefore = lensOf(*srv, "rad");
  app.scroll(3.0);
  app.step();  // flushes the nudge
  const std::int64_t wheelSeq = app.session().lastSeqSent();
  ASSERT_GT(wheelSeq, keySeq) << "the wheel sent nothing";
  ASSERT_TRUE(stepUntil(app, [&] { return settled(wheelSeq); })) << "no frame includes the wheel";
  const json lensAfter = lensOf(*srv, "rad");
  const auto& q = lensBefore["orientation"];
  const glm::dquat orientation(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(),
                               q[3].get<double>());
  const glm::dvec3 axis = orientation * glm::dvec3(0, 0, 1);
  for (int i = 0; i < 3; ++i) {
    // 1e-6 mm: the server's float round trip of the pose.
    EXPECT_NEAR(lensAfter["position"][i].get<double>() - lensBefore["position"][i].get<double>(),
                6.0 * axis[i], 1e-6)
        << i;
  }

  // The window is resized (no window manager: the size applies at once): the client asks for
  // the new viewport and the frames come at the window's new size.
  glfwSetWindowSize(handle, 96, 72);
  ASSERT_TRUE(stepUntil(app, [&] {
    return app.window()->width() == 96 && app.window()->height() == 72;
  })) << "the window did not resize";
  ASSERT_TRUE(stepUntil(app, [&] {
    const client::ViewFrame* f = ownFrame(app);
    return f && (f->header.flags & protocol::kFrameFullQuality) && f->image.width == 96 &&
           f->image.height == 72;
  })) << "no frame at the new window size";
  EXPECT_EQ(userOf(*srv, "rad")["viewport"], json({{"width", 96}, {"height", 72}}));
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
  // The surgeon's client acts on the radiologist's lens: refused, named, kept, and the client runs
  // on.
  app.session().send({{"type", "lens_nudge"}, {"target", "rad"}, {"translate_mm", {0, 0, 1}}});
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().errorsReceived() > 0; }));
  EXPECT_NE(app.session().lastError().find("denied"), std::string::npos)
      << app.session().lastError();
  ASSERT_TRUE(stepUntil(app, [&] { return ownFrame(app) != nullptr; }));
  EXPECT_NE(app.hudInfo().error.find("denied"), std::string::npos) << "the HUD shows the error";
  // The radiologist takes control of the surgeon's lens and locks it to depth only: the surgeon's
  // HUD says who controls it and what is locked.
  {
    TestClient rad(port);
    rad.hello("token-radiologist-0001");
    rad.send({{"type", "take_control"}, {"target", "sur"}, {"seq", 1}});
    rad.send({{"type", "lock"}, {"target", "sur"}, {"depth_only", true}, {"seq", 2}});
    ASSERT_TRUE(rad.waitText([](const json& j) {
      return j.value("type", "") == "ack" && j.contains("seq") && j["seq"] == json(2);
    }));
    const std::vector<std::string> want{"rad controls sur (locked: depth only)"};
    EXPECT_TRUE(stepUntil(app, [&] { return app.hudInfo().control == want; }))
        << (app.hudInfo().control.empty() ? std::string("no control line")
                                          : app.hudInfo().control.front());
  }
  // The server goes away and comes back on the same port: the client reconnects by itself and its
  // subscription (its own view) brings frames again.
  srv->stop();
  srv.reset();
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() != client::Link::Connected; }));
  cfg.port = port;
  srv = startServer(cfg);
  ASSERT_TRUE(stepUntil(app, [&] {
    return app.session().connects() >= 2 && ownFrame(app) != nullptr;
  })) << app.session().linkText();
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
  EXPECT_TRUE(stepUntil(room, [&] {
    return tilesAre({"rad", "sur"});
  })) << "a joining user gets a tile";
  sur.reset();  // the surgeon leaves
  EXPECT_TRUE(stepUntil(room, [&] { return room.roomUsers() == std::vector<std::string>{"rad"}; }))
      << "a leaving user's tile goes";
}

// Tried as a radiologist would before a reading: with the server's stills lossless, F12 saves
// the view shown, and the saved file holds the renderer's exact image above its caption.
TEST(ClientWindowE2E, F12SavesTheShownViewLosslessWithACaption) {
  std::string why;
  auto window = openWindow(64, 48, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  auto cfg = server::ServerConfig(testConfig());
  cfg.stillCodec = server::ServerConfig::StillCodec::Png;
  auto srv = startServer(cfg);
  ClientOptions o = optionsFor(srv->port(), "token-radiologist-0001");
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("lensroom-f12-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  o.stillsDir = dir.string();
  o.hud = true;  // the HUD is drawn over the window, never into the still
  ClientApp app(o, std::move(window));
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() == client::Link::Connected; }))
      << app.session().linkText();
  const std::int64_t traceSeq = app.session().send({{"type", "trace"}, {"enabled", false}});
  ASSERT_TRUE(stepUntil(app, [&] { return settledAt(app, traceSeq, 64, 48); }))
      << "no full-quality 64x48 frame";
  const client::ViewFrame shown = *ownFrame(app);
  EXPECT_EQ(shown.header.codec, protocol::Codec::Png);
  app.key(GLFW_KEY_F12, 0);
  const std::filesystem::path path =
      dir / ("lensroom-rad-self-" + std::to_string(shown.header.sessionTimeUs / 1000) + ".png");
  ASSERT_TRUE(std::filesystem::exists(path)) << "F12 wrote nothing at " << path;
  EXPECT_EQ(app.hudInfo().notice, "saved " + path.string());
  const std::string bytes = readFile(path);
  const Image saved =
      server::decodePng(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  ASSERT_EQ(saved.width, 64);
  ASSERT_GT(saved.height, 48);
  Image top(64, 48);
  std::copy(saved.rgba.begin(), saved.rgba.begin() + top.rgba.size(), top.rgba.begin());
  const FrameSnapshot snap = srv->inspect([&](const server::Session& s) {
    return s.snapshot(shown.header.viewId, shown.header.sessionTimeUs);
  });
  const Image want = ReferenceRenderer().render(snap, srv->renderSettings(true)).image;
  EXPECT_EQ(top.rgba, want.rgba) << "the still is the reference's exact image";
  EXPECT_NE(bytes.find("full quality, PNG lossless"), std::string::npos) << "caption text chunk";
  std::filesystem::remove_all(dir);
}

// Tried as a radiologist would in a meeting, through the window's own input: resize and reshape
// the lens, reveal what was carved, chromadepth and the sub-volume's front plane, turn the view,
// copy the lens onto the surgeon's, then the bird's-eye view with every lens's outline on the
// screen where its pose projects.
TEST(ClientWindowE2E, MeetingKeysReachTheServerAndTheBirdseyeOutlinesAreOnScreen) {
  constexpr int kW = 96, kH = 96;
  std::string why;
  auto window = openWindow(kW, kH, &why);
  if (!window) LENSROOM_SKIP_OR_FAIL_IN_CI("no X display for the client window: " + why);
  GLFWwindow* handle = window->handle();
  auto srv = startServer();
  ClientApp app(optionsFor(srv->port(), "token-radiologist-0001"), std::move(window));
  app.keepPixels(true);
  ASSERT_TRUE(stepUntil(app, [&] { return app.session().link() == client::Link::Connected; }))
      << app.session().linkText();
  const std::int64_t traceSeq = app.session().send({{"type", "trace"}, {"enabled", false}});
  auto settled = [&](std::int64_t seq) { return settledAt(app, seq, kW, kH); };
  ASSERT_TRUE(stepUntil(app, [&] { return settled(traceSeq); }));
  ASSERT_TRUE(stepUntil(app, [&] { return !app.context().traceEnabled; }));
  // A key, then the server's state and the client's copy of it both show its effect.
  auto press = [&](int key, int mods, const std::function<bool(const json& rad)>& done) {
    app.key(key, mods);
    return stepUntil(app, [&] {
      return done(userOf(*srv, "rad")) && done(*[&] {
               for (const auto& u : app.session().state()["users"])
                 if (u["id"] == "rad") return &u;
               static const json none;
               return &none;
             }());
    });
  };
  const json before = userOf(*srv, "rad");
  const double side = before["lens"]["size"][0].get<double>();
  EXPECT_TRUE(press(GLFW_KEY_PERIOD, 0, [&](const json& u) {
    return u["lens"]["size"].is_array() &&
           std::abs(u["lens"]["size"][0].get<double>() - 1.1 * side) < 1e-3;
  })) << ". : the lens 10 % larger";
  const std::string shape = before["lens"]["shape"];
  EXPECT_TRUE(press(GLFW_KEY_B, 0, [&](const json& u) { return u["lens"]["shape"] != shape; }))
      << "b: the next shape";
  EXPECT_TRUE(press(GLFW_KEY_O, 0, [&](const json& u) {
    return u["regions"]["sculpt"]["mode"] == "volume";
  })) << "o: reveal the carved region";
  EXPECT_TRUE(press(GLFW_KEY_G, 0, [&](const json& u) {
    return u["regions"]["focus"]["chromadepth"] == true;
  })) << "g: chromadepth";
  EXPECT_TRUE(press(GLFW_KEY_KP_3, 0, [&](const json& u) {
    return u["regions"]["focus"]["subvolume"].is_array() &&
           std::abs(u["regions"]["focus"]["subvolume"][0].get<double>() - 0.05) < 1e-9;
  })) << "keypad 3: the front plane 5 % farther";

  // A right drag turns the view about its target; the next frame shows the model turned.
  const json eye = userOf(*srv, "rad")["camera"]["eye"];
  const std::vector<std::uint8_t> unturned = ownFrame(app)->image.rgba;
  app.mouseButton(GLFW_MOUSE_BUTTON_RIGHT, true, 0);
  app.mouseMove(40, 40, 0);
  app.mouseMove(80, 40, 0);
  app.mouseButton(GLFW_MOUSE_BUTTON_RIGHT, false, 0);
  app.step();
  const std::int64_t turnSeq = app.session().lastSeqSent();
  ASSERT_TRUE(stepUntil(app, [&] { return settled(turnSeq); })) << "no frame includes the turn";
  EXPECT_NE(userOf(*srv, "rad")["camera"]["eye"], eye);
  EXPECT_GT(maxAbsDiff(ownFrame(app)->image.rgba, unturned), 40);

  // 1 acts on the surgeon's lens, c takes control of it, k copies mine onto it (pose, shape and
  // size).
  app.key(GLFW_KEY_1, 0);
  ASSERT_TRUE(press(GLFW_KEY_C, 0, [&](const json&) {
    return userOf(*srv, "sur")["controller"] == "rad";
  })) << "c: control of the surgeon's lens";
  app.session().send(
      {{"type", "lens_nudge"}, {"target", "sur"}, {"translate_mm", {15.0, 0.0, 0.0}}});
  ASSERT_TRUE(stepUntil(app, [&] {
    return userOf(*srv, "sur")["lens"]["position"] != userOf(*srv, "rad")["lens"]["position"];
  }));
  app.key(GLFW_KEY_K, 0);
  ASSERT_TRUE(stepUntil(app, [&] {
    const json sur = userOf(*srv, "sur")["lens"], rad = userOf(*srv, "rad")["lens"];
    return sur["position"] == rad["position"] && sur["shape"] == rad["shape"] &&
           sur["size"] == rad["size"];
  })) << "k: the surgeon's lens where mine is, of my shape and size";
  // The surgeon's lens moved beside mine (its side and a half along its x), for the outlines.
  app.session().send(
      {{"type", "lens_nudge"}, {"target", "sur"}, {"translate_mm", {1.65 * side, 0.0, 0.0}}});
  app.key(GLFW_KEY_0, 0);

  // v: the bird's-eye view, with the outlines drawn over it on the screen.
  app.key(GLFW_KEY_V, 0);
  ASSERT_EQ(app.shownView(), "birdseye");
  ASSERT_TRUE(stepUntil(app, [&] {
    const auto id = app.session().viewId("birdseye");
    const client::ViewFrame* f = id ? app.session().frame(*id) : nullptr;
    return f && (f->header.flags & protocol::kFrameFullQuality) && f->image.width == kW &&
           f->header.lastInputSeq >= app.session().lastSeqSent();
  })) << "no full-quality bird's-eye frame after the nudge";
  app.step();
  app.step();
  int wx = 0, wy = 0;
  glfwGetWindowPos(handle, &wx, &wy);
  const std::vector<std::uint8_t> screen = rootScreenshot(wx, wy, kW, kH, &why);
  ASSERT_EQ(screen.size(), static_cast<std::size_t>(kW * kH * 4)) << why;
  const auto outlines =
      client::lensOutlines(app.session().state(), 1.0, client::Rect{0, 0, float(kW), float(kH)});
  ASSERT_EQ(outlines.size(), 2u) << "two lenses: the radiologist's and the surgeon's";
  for (const client::LensOutline& o : outlines) {
    int inside = 0, coloured = 0;
    for (std::size_t i = 0; i + 1 < o.segments.size(); i += 2) {
      const glm::dvec2 m = 0.5 * (o.segments[i] + o.segments[i + 1]);
      const int x = static_cast<int>(m.x), y = static_cast<int>(m.y);
      if (x < 2 || y < 2 || x >= kW - 2 || y >= kH - 2) continue;
      ++inside;
      bool near = false;  // a 2-pixel line: the owner's colour within a pixel of the midpoint
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const std::uint8_t* p = &screen[(static_cast<std::size_t>(y + dy) * kW + x + dx) * 4];
          near |= std::abs(p[0] - o.colour.r * 255) < 40 &&
                  std::abs(p[1] - o.colour.g * 255) < 40 && std::abs(p[2] - o.colour.b * 255) < 40;
        }
      }
      coloured += near;
    }
    // The segments' midpoints on the screen are in the owner's colour, but where the other
    // lens's lines or a name label cross them (measured: 75 % of the radiologist's sphere, whose
    // edge-on ellipses lie under the surgeon's label; none without outlines).
    EXPECT_GT(inside, 4) << o.owner << "'s outline is off the screen";
    EXPECT_GE(coloured * 10, inside * 6) << o.owner << ": " << coloured << " of " << inside
                                         << " segment midpoints in the owner's colour";
  }
}

}  // namespace
}  // namespace lensroom::test
