// The browser viewer (web/) in a real browser: Debian's chromium, headless, driven over the
// DevTools protocol (tests/web/cdp.h), against a real server on loopback that serves the page.
// Tried as a specialist on a locked-down PC would: open the link, see the view, drag and press
// keys; as the meeting-room screen: a tile per user; and through a server restart.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "renderer/core/image.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"
#include "tests/web/cdp.h"

namespace lensroom::test {
namespace {

using nlohmann::json;

constexpr int kWidth = 320, kHeight = 240;  // the browser window (CSS pixels, scale 1)

std::string readSource(const std::string& rel) {
  std::ifstream f(sourceDir() / rel, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string pageUrl(int port, const std::string& fragment) {
  return "http://127.0.0.1:" + std::to_string(port) + "/#" + fragment;
}

// The RGB pixels of a canvas (by element id) and, decoded again from the frame message the viewer
// kept, the view's newest frame; with the frame's header.
struct Shown {
  Image canvas, decoded;
  json header;
};

std::string b64decode(const std::string& s) {
  static const std::string abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  int val = 0, bits = -8;
  for (char c : s) {
    const auto p = abc.find(c);
    if (p == std::string::npos) continue;
    val = (val << 6) + static_cast<int>(p);
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((val >> bits) & 0xff));
      bits -= 8;
    }
  }
  return out;
}

Image rgbaToImage(const std::string& rgba, int w, int h) {
  Image img(w, h);
  if (rgba.size() != img.rgba.size()) throw std::runtime_error("pixel data of the wrong size");
  std::copy(rgba.begin(), rgba.end(), img.rgba.begin());
  return img;
}

// JavaScript: the canvas's pixels and the frame's own decode, as base64 RGBA.
constexpr const char* kReadShown = R"js((async (canvasId, viewName) => {
  const v = window.lensroom;
  const f = v.session.frameOf(viewName);
  const canvas = document.getElementById(canvasId);
  const pixels = (c) => {
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let s = '';
    for (let i = 0; i < d.length; i += 8192) s += String.fromCharCode(...d.subarray(i, i + 8192));
    return btoa(s);
  };
  const again = await createImageBitmap(f.blob);
  const off = document.createElement('canvas');
  off.width = again.width;
  off.height = again.height;
  off.getContext('2d').drawImage(again, 0, 0);
  const h = f.header;
  return {canvas: pixels(canvas), width: canvas.width, height: canvas.height, decoded: pixels(off),
          header: {viewId: h.viewId, flags: h.flags, sessionTimeUs: h.sessionTimeUs,
                   width: h.width, height: h.height, lastInputSeq: h.lastInputSeq,
                   frameNumber: Number(h.frameNumber)}};
}))js";

Shown readShown(Chromium& b, const std::string& page, const std::string& canvasId,
                const std::string& view) {
  const json r = b.eval(page, std::string(kReadShown) + "('" + canvasId + "', '" + view + "')");
  Shown s;
  s.header = r["header"];
  s.canvas = rgbaToImage(b64decode(r["canvas"]), r["width"], r["height"]);
  s.decoded = rgbaToImage(b64decode(r["decoded"]), s.header["width"], s.header["height"]);
  return s;
}

// The view shows a full-quality frame that has been drawn, and nothing is pending on the server.
std::string settled(const std::string& view) {
  return "(() => { const v = window.lensroom; const f = v && v.session.frameOf('" + view +
         "'); return f && (f.header.flags & 1) && v.shownCount === f.count; })()";
}

// Waits until the view's shown frame is full quality and no newer one came for a second (input
// applied, animations such as the trace's fading over): the frame shows the session's state.
bool waitQuiet(Chromium& b, const std::string& page, const std::string& view) {
  const std::string number =
      "Number(window.lensroom.session.frameOf('" + view + "').header.frameNumber)";
  for (int k = 0; k < 60; ++k) {
    if (!b.waitFor(page, settled(view))) return false;
    const json before = b.eval(page, number);
    std::this_thread::sleep_for(1000ms);
    if (b.eval(page, number) == before && b.eval(page, "!!" + settled(view)) == true) return true;
  }
  return false;
}

void savePng(const std::string& test, const std::string& name, const std::string& base64) {
  const std::string bytes = b64decode(base64);
  std::ofstream(artifactDir(test) / name, std::ios::binary) << bytes;
}

json userOf(server::RenderServer& srv, const std::string& id) {
  const json st = srv.inspect([](const server::Session& s) { return s.stateJson(0); });
  for (const auto& u : st["users"]) {
    if (u["id"] == id) return u;
  }
  return json();
}

double distance(const json& a, const json& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    d += (a[i].get<double>() - b[i].get<double>()) * (a[i].get<double>() - b[i].get<double>());
  }
  return std::sqrt(d);
}

// Waits until the user's lens stops changing (the viewer sends a frame's worth of input at a time).
json settledLens(server::RenderServer& srv, const std::string& id) {
  json last = userOf(srv, id)["lens"];
  for (int k = 0; k < 40; ++k) {
    std::this_thread::sleep_for(250ms);
    json now = userOf(srv, id)["lens"];
    if (now == last && k >= 2) return now;
    last = std::move(now);
  }
  return last;
}

TEST(BrowserViewer, ShowsTheServersFrameAsTheReferenceRendersIt) {
  auto srv = startServer();
  Chromium browser(kWidth, kHeight);
  const std::string page = browser.open(pageUrl(srv->port(), "token=token-radiologist-0001"));
  ASSERT_TRUE(
      browser.waitFor(page, "window.lensroom && window.lensroom.session.link === 'connected'"))
      << "never connected; chromium log: " << browser.logPath();
  // The token left the address bar at once.
  EXPECT_EQ(browser.eval(page, "location.href.includes('token')"), false);
  // The viewport follows the canvas: the server renders the view at the window's size.
  ASSERT_TRUE(waitQuiet(browser, page, "self"));
  const Shown s = readShown(browser, page, "frame", "self");
  EXPECT_EQ(s.header["width"], kWidth);
  EXPECT_EQ(s.header["height"], kHeight);
  // The canvas holds the decoded server frame, pixel for pixel (the HUD and the depth tool lie on
  // their own layers over it).
  ASSERT_EQ(s.canvas.width, s.decoded.width);
  ASSERT_EQ(s.canvas.height, s.decoded.height);
  EXPECT_EQ(compareImages(s.canvas, s.decoded).rgb.maxAbs, 0.0);
  // ... and that is what the CPU reference renders for the frame's snapshot, within JPEG loss.
  const auto view = static_cast<server::ViewId>(s.header["viewId"].get<int>());
  const std::int64_t t = s.header["sessionTimeUs"];
  const FrameSnapshot snap =
      srv->inspect([&](const server::Session& ses) { return ses.snapshot(view, t); });
  const Image want = ReferenceRenderer().render(snap, srv->renderSettings(true)).image;
  const ImageMetrics m = compareImages(s.canvas, want);
  // JPEG q95 4:4:4 (testConfig): 32 dB as in the server's own end-to-end test.
  EXPECT_GT(m.rgb.psnr, 32.0) << "rmse " << m.rgb.rmse;
  RecordProperty("canvas_psnr_db", std::to_string(m.rgb.psnr));
  // The HUD says who and where; the policy refused no script or style of the page.
  const std::string hud = browser.eval(page, "document.getElementById('hud').textContent");
  EXPECT_NE(hud.find("Radiologist (radiologist)  view self"), std::string::npos) << hud;
  EXPECT_NE(hud.find("connected"), std::string::npos) << hud;
  // The depth tool lies bottom right on the overlay: the context's light grey and, for this lens,
  // the dark grey of the lens share or the green of the sub-volume's.
  const json pie = browser.eval(page, R"js((() => {
    const c = document.getElementById('overlay');
    const r = Math.min(48, Math.max(12, Math.min(c.width, c.height) * 0.08));
    const d = c.getContext('2d').getImageData(c.width - 2 * r - 10, c.height - 2 * r - 10, 2 * r, 2 * r).data;
    let light = 0, lens = 0;
    for (let i = 0; i < d.length; i += 4) {
      if (d[i + 3] < 100) continue;
      if (d[i] > 180 && d[i + 1] > 180) ++light;
      else if ((d[i] < 120 && d[i + 1] < 120) || (d[i + 1] > 150 && d[i] < 80)) ++lens;
    }
    return {light, lens};
  })())js");
  EXPECT_GT(pie["light"].get<int>(), 50) << pie;
  EXPECT_GT(pie["lens"].get<int>(), 50) << pie;
  // An inline script is refused by the page's Content-Security-Policy.
  browser.eval(page,
               "(() => { const e = document.createElement('script'); e.textContent = "
               "'window.inlineRan = true'; document.head.appendChild(e); })()");
  EXPECT_EQ(browser.eval(page, "window.inlineRan === true"), false);
  const json shot = browser.call("Page.captureScreenshot", {{"format", "png"}}, page);
  savePng("BrowserViewer", "viewer.png", shot["data"]);
}

TEST(BrowserViewer, ADragAndAKeyReachTheServerAndTheNextFrameShowsThem) {
  auto srv = startServer();
  Chromium browser(kWidth, kHeight);
  const std::string page = browser.open(pageUrl(srv->port(), "token=token-radiologist-0001"));
  ASSERT_TRUE(browser.waitFor(page, settled("self")));
  auto lensOf = [&](const std::string& user) { return userOf(*srv, user); };
  const json before = lensOf("rad");
  const std::int64_t frameBefore =
      browser.eval(page, "Number(window.lensroom.session.frameOf('self').header.frameNumber)");
  // A left drag across the view moves the lens in the view plane.
  auto mouse = [&](const char* type, int x, int y, int buttons) {
    browser.call("Input.dispatchMouseEvent",
                 {{"type", type},
                  {"x", x},
                  {"y", y},
                  {"button", "left"},
                  {"buttons", buttons},
                  {"clickCount", 1}},
                 page);
  };
  mouse("mousePressed", 160, 120, 1);
  for (int i = 1; i <= 8; ++i) mouse("mouseMoved", 160 + 5 * i, 120, 1);
  mouse("mouseReleased", 200, 120, 0);
  ASSERT_TRUE(browser.waitFor(page, "window.lensroom.session.latencyMs >= 0"));
  for (int k = 0; k < 100 && lensOf("rad")["lens"]["position"] == before["lens"]["position"]; ++k)
    std::this_thread::sleep_for(50ms);
  EXPECT_NE(lensOf("rad")["lens"]["position"], before["lens"]["position"]);
  // m: the next focus mode, as in the GLFW client.
  browser.call("Input.dispatchKeyEvent",
               {{"type", "keyDown"}, {"code", "KeyM"}, {"key", "m"}, {"windowsVirtualKeyCode", 77}},
               page);
  browser.call("Input.dispatchKeyEvent",
               {{"type", "keyUp"}, {"code", "KeyM"}, {"key", "m"}, {"windowsVirtualKeyCode", 77}},
               page);
  const std::string modeBefore = before["regions"]["focus"]["mode"];
  for (int k = 0; k < 100 && lensOf("rad")["regions"]["focus"]["mode"] == modeBefore; ++k)
    std::this_thread::sleep_for(50ms);
  EXPECT_NE(lensOf("rad")["regions"]["focus"]["mode"], modeBefore);
  // The frame shown afterwards includes both inputs (its header echoes the last seq sent).
  const std::int64_t lastSeq = browser.eval(page, "window.lensroom.session.seq - 1");
  ASSERT_TRUE(
      browser.waitFor(page, "window.lensroom.session.frameOf('self').header.lastInputSeq >= " +
                                std::to_string(lastSeq) + " && " + settled("self")));
  EXPECT_GT(browser.eval(page, "Number(window.lensroom.session.frameOf('self').header.frameNumber)")
                .get<std::int64_t>(),
            frameBefore);
  ASSERT_TRUE(waitQuiet(browser, page, "self"));
  const Shown s = readShown(browser, page, "frame", "self");
  const FrameSnapshot snap = srv->inspect([&](const server::Session& ses) {
    return ses.snapshot(s.header["viewId"].get<server::ViewId>(),
                        s.header["sessionTimeUs"].get<std::int64_t>());
  });
  const Image want = ReferenceRenderer().render(snap, srv->renderSettings(true)).image;
  EXPECT_GT(compareImages(s.canvas, want).rgb.psnr, 32.0);
}

TEST(BrowserViewer, TheWheelAndTwoFingersMoveTheLensInDepthAndTwistIt) {
  auto srv = startServer();
  Chromium browser(kWidth, kHeight);
  const std::string page = browser.open(pageUrl(srv->port(), "token=token-radiologist-0001"));
  ASSERT_TRUE(browser.waitFor(page, settled("self")));
  const json start = userOf(*srv, "rad")["lens"];
  // Three wheel notches away from the user: 3 x 2 mm along the lens axis.
  browser.call("Input.dispatchMouseEvent",
               {{"type", "mouseWheel"}, {"x", 160}, {"y", 120}, {"deltaX", 0}, {"deltaY", -300}},
               page);
  const json wheeled = settledLens(*srv, "rad");
  EXPECT_NEAR(distance(wheeled["position"], start["position"]), 6.0, 1e-6);
  EXPECT_EQ(wheeled["orientation"], start["orientation"]);
  // Two fingers 60 pixels apart spread to 120: 60 / 40 notches deeper, 3 mm.
  auto touch = [&](const char* type, std::vector<std::array<double, 2>> points) {
    json tp = json::array();
    for (std::size_t i = 0; i < points.size(); ++i)
      tp.push_back({{"x", points[i][0]}, {"y", points[i][1]}, {"id", static_cast<int>(i)}});
    browser.call("Input.dispatchTouchEvent", {{"type", type}, {"touchPoints", tp}}, page);
  };
  touch("touchStart", {{130, 120}, {190, 120}});
  for (int i = 1; i <= 6; ++i) touch("touchMove", {{130.0 - 5 * i, 120}, {190.0 + 5 * i, 120}});
  touch("touchEnd", {});
  const json pinched = settledLens(*srv, "rad");
  EXPECT_NEAR(distance(pinched["position"], wheeled["position"]), 3.0, 1e-6);
  EXPECT_EQ(pinched["orientation"], wheeled["orientation"]);
  // The same two fingers turned a quarter turn about their midpoint: the lens twists about its
  // axis by a quarter turn and stays where it is.
  touch("touchStart", {{100, 120}, {220, 120}});
  for (int i = 1; i <= 9; ++i) {
    const double a = 3.14159265358979 / 2 * i / 9;
    touch("touchMove", {{160 - 60 * std::cos(a), 120 - 60 * std::sin(a)},
                        {160 + 60 * std::cos(a), 120 + 60 * std::sin(a)}});
  }
  touch("touchEnd", {});
  const json twisted = settledLens(*srv, "rad");
  EXPECT_LT(distance(twisted["position"], pinched["position"]), 1e-6);
  // The relative rotation's angle: 2 acos(|q0 . q1|).
  double dot = 0;
  for (int i = 0; i < 4; ++i)
    dot += twisted["orientation"][i].get<double>() * pinched["orientation"][i].get<double>();
  EXPECT_NEAR(2 * std::acos(std::min(1.0, std::fabs(dot))), 3.14159265358979 / 2, 0.01);
}

TEST(BrowserViewer, RoomModeShowsOneTilePerUserFollowingJoinsAndLeaves) {
  auto srv = startServer();
  Chromium browser(640, 360);
  const std::string page =
      browser.open(pageUrl(srv->port(), "token=token-observer-0000001&room=1"));
  ASSERT_TRUE(
      browser.waitFor(page, "window.lensroom && window.lensroom.session.link === 'connected'"));
  const std::string tiles =
      "[...document.querySelectorAll('#room-tiles .tile')].map((t) => t.dataset.user).join(',')";
  // The observer has no view of its own: no tile yet.
  ASSERT_TRUE(browser.waitFor(page, tiles + " === ''"));
  auto rad = std::make_unique<TestClient>(srv->port());
  rad->hello("token-radiologist-0001");
  ASSERT_TRUE(browser.waitFor(page, tiles + " === 'rad'")) << browser.eval(page, tiles);
  TestClient sur(srv->port());
  sur.hello("token-surgeon-00000001");
  ASSERT_TRUE(browser.waitFor(page, tiles + " === 'rad,sur'")) << browser.eval(page, tiles);
  // Every tile and the bird's-eye view show frames, each labelled with the user's name and role.
  ASSERT_TRUE(
      browser.waitFor(page, "[...window.lensroom.tiles.values()].every((t) => t.count >= 0) && " +
                                std::string(settled("birdseye"))));
  // Labels are drawn on the animation frame after the state that names the user.
  EXPECT_TRUE(browser.waitFor(
      page, "window.lensroom.tiles.get('sur').label.textContent === 'Surgeon (surgeon)'"))
      << browser.eval(page, "window.lensroom.tiles.get('sur').label.textContent");
  const json shot = browser.call("Page.captureScreenshot", {{"format", "png"}}, page);
  savePng("BrowserViewer", "room.png", shot["data"]);
  // A refused action is shown and nothing else happens: an observer may not sculpt.
  browser.call("Input.dispatchKeyEvent",
               {{"type", "keyDown"}, {"code", "KeyS"}, {"key", "s"}, {"windowsVirtualKeyCode", 83}},
               page);
  ASSERT_TRUE(browser.waitFor(
      page,
      "document.getElementById('hud').textContent.includes('error: denied: observer.sculpt')"))
      << browser.eval(page, "document.getElementById('hud').textContent");
  EXPECT_EQ(browser.eval(page, "window.lensroom.session.link"), "connected");
  rad.reset();  // leaves
  ASSERT_TRUE(browser.waitFor(page, tiles + " === 'sur'")) << browser.eval(page, tiles);
}

TEST(BrowserViewer, ADroppedConnectionReconnectsAndRestoresItsSubscription) {
  auto cfg = testConfig();
  auto srv = startServer(cfg);
  const int port = srv->port();
  Chromium browser(kWidth, kHeight);
  const std::string page =
      browser.open(pageUrl(port, "token=token-radiologist-0001&view=birdseye"));
  ASSERT_TRUE(browser.waitFor(page, settled("birdseye")));
  srv.reset();  // the server goes away ...
  ASSERT_TRUE(browser.waitFor(page, "window.lensroom.session.link === 'waiting'"));
  // The HUD is redrawn on the next animation frame, not at the moment the link changes.
  EXPECT_TRUE(
      browser.waitFor(page, "document.getElementById('hud').textContent.includes('disconnected')"))
      << browser.eval(page, "document.getElementById('hud').textContent");
  cfg.port = port;  // ... and comes back on the same port
  srv = startServer(cfg);
  ASSERT_TRUE(browser.waitFor(
      page, "window.lensroom.session.connects === 2 && " + std::string(settled("birdseye"))))
      << browser.eval(page, "window.lensroom.session.linkText()");
  EXPECT_EQ(browser.eval(page, "window.lensroom.shownView"), "birdseye");
  // v steps on from the view shown (the link chose the bird's-eye view): to the next one.
  browser.call("Input.dispatchKeyEvent",
               {{"type", "keyDown"}, {"code", "KeyV"}, {"key", "v"}, {"windowsVirtualKeyCode", 86}},
               page);
  ASSERT_TRUE(browser.waitFor(page, "window.lensroom.shownView === 'sur'"))
      << browser.eval(page, "window.lensroom.shownView");
  ASSERT_TRUE(browser.waitFor(page, settled("sur")));
  // Replaced by another connection of the same user: the viewer says so and stays away.
  TestClient other(port);
  other.hello("token-radiologist-0001");
  ASSERT_TRUE(browser.waitFor(page, "window.lensroom.session.link === 'refused'"));
  std::this_thread::sleep_for(600ms);
  EXPECT_EQ(browser.eval(page, "window.lensroom.session.connects"), 2);
  EXPECT_TRUE(other.conn().open());
}

TEST(BrowserViewer, TheSharedKeyOutlineAndStudyTablesHoldInTheBrowser) {
  auto srv = startServer();
  Chromium browser(kWidth, kHeight);
  const std::string page = browser.open(pageUrl(srv->port(), ""));
  // Without a token in the fragment the page asks for one.
  ASSERT_TRUE(browser.waitFor(page, "!document.getElementById('join').hidden"));
  auto run = [&](const std::string& runnerFile, const std::string& fn, const std::string& module,
                 const std::string& tableFile) {
    std::string runner = readSource(runnerFile);
    // The runner is an ES module; evaluated here as a function body (export keywords dropped).
    for (std::size_t p; (p = runner.find("export ")) != std::string::npos;) runner.erase(p, 7);
    const std::string expr = "(async () => { " + runner + "\n return " + fn + "(await import('" +
                             module + "'), " + readSource(tableFile) + "); })()";
    return browser.eval(page, expr);
  };
  const json input =
      run("tests/web/input_cases.js", "runInputCases", "/input.js", "tests/web/input_cases.json");
  EXPECT_GT(input["passed"].get<int>(), 30);
  EXPECT_TRUE(input["failures"].empty()) << input["failures"].dump(1);
  const json study =
      run("tests/web/study_cases.js", "runStudyCases", "/study.js", "tests/web/study_cases.json");
  EXPECT_GT(study["passed"].get<int>(), 20);
  EXPECT_TRUE(study["failures"].empty()) << study["failures"].dump(1);
  if (std::filesystem::exists(sourceDir() / "tests/web/outline_cases.js")) {
    const json outline = run("tests/web/outline_cases.js", "runOutlineCases", "/outline.js",
                             "tests/web/outline_cases.json");
    EXPECT_EQ(outline["passed"], true);
    EXPECT_TRUE(outline["failures"].empty()) << outline["failures"].dump(1);
  }
}

}  // namespace
}  // namespace lensroom::test
