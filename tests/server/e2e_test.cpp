// End to end on loopback: the real server, the CPU reference renderer at 32x32, and test clients
// that play a radiologist, a surgeon and an observer.
#include <atomic>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "client/jpeg_decoder.h"
#include "protocol/json_reader.h"
#include "renderer/core/frame_plan.h"
#include "renderer/core/image.h"
#include "server/jpeg.h"
#include "server/png.h"
#include "ws_test_util.h"

namespace lensroom::test {
namespace {

using nlohmann::json;

bool isError(const json& j, const std::string& code, std::int64_t seq) {
  return j.value("type", "") == "error" && j.value("code", "") == code && j.value("seq", -1) == seq;
}
bool isAck(const json& j, std::int64_t seq) {
  return j.value("type", "") == "ack" && j.value("seq", -1) == seq;
}

const json* userIn(const json& state, const std::string& id) {
  for (const auto& u : state["users"]) {
    if (u["id"] == id) return &u;
  }
  return nullptr;
}

TEST(ServerE2E, MeetingOfRadiologistSurgeonAndObserver) {
  auto srv = startServer();
  TestClient rad(srv->port()), sur(srv->port()), obs(srv->port());
  ASSERT_TRUE(rad.ok() && sur.ok() && obs.ok());
  const json w = rad.hello("token-radiologist-0001");
  EXPECT_EQ(w["protocol"], 1);
  EXPECT_EQ(w["you"]["role"], "radiologist");
  EXPECT_EQ(w["views"].size(), 3u);  // birdseye, rad, sur
  sur.hello("token-surgeon-00000001");
  obs.hello("token-observer-0000001");
  // No trace: the views settle as soon as the inputs stop (the trace would animate for seconds).
  sur.send({{"type", "trace"}, {"enabled", false}});
  rad.send({{"type", "trace"}, {"enabled", false}});

  rad.send({{"type", "subscribe"}, {"views", {"self", "birdseye"}}, {"seq", 1}});
  sur.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  obs.send({{"type", "subscribe"}, {"views", {"birdseye", "rad", "sur"}}, {"seq", 1}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 1); }));
  ASSERT_TRUE(obs.waitText([](const json& j) { return isAck(j, 1); }));

  // The radiologist takes the surgeon's lens, locks it to depth only and pushes it 4 mm deeper.
  rad.send({{"type", "take_control"}, {"target", "sur"}, {"seq", 2}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 2); }));
  rad.send({{"type", "lock"}, {"target", "sur"}, {"depth_only", true}, {"seq", 3}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 3); }));
  const json before = srv->inspect([](const server::Session& s) { return s.stateJson(0); });
  rad.send({{"type", "lens_nudge"}, {"target", "sur"}, {"translate_mm", {0, 0, 4}}, {"seq", 4}});
  // Every user sees the control and lock state (the observer's overlay draws it).
  const json oldPosition = (*userIn(before, "sur"))["lens"]["position"];
  const auto st = obs.waitText([&](const json& j) {
    if (j.value("type", "") != "state") return false;
    const json* u = userIn(j, "sur");
    return u && (*u)["controller"] == "rad" && (*u)["locks"]["depth_only"] == true &&
           (*u)["lens"]["position"] != oldPosition;
  });
  ASSERT_TRUE(st);
  const json after = srv->inspect([](const server::Session& s) { return s.stateJson(0); });
  EXPECT_NE((*userIn(after, "sur"))["lens"]["position"],
            (*userIn(before, "sur"))["lens"]["position"]);

  // The surgeon tries to move the locked DOF, and the radiologist's lens: both refused, named.
  sur.send({{"type", "lens_nudge"}, {"translate_mm", {5, 0, 0}}, {"seq", 10}});
  const auto e1 = sur.waitText([](const json& j) { return isError(j, "dof_locked", 10); });
  ASSERT_TRUE(e1);
  EXPECT_EQ((*e1)["rule"], "surgeon.move_lens.self");
  EXPECT_EQ((*e1)["field"], "/translate_mm");
  sur.send({{"type", "lens_nudge"}, {"target", "rad"}, {"translate_mm", {0, 0, 1}}, {"seq", 11}});
  const auto e2 = sur.waitText([](const json& j) { return isError(j, "denied", 11); });
  ASSERT_TRUE(e2);
  EXPECT_EQ((*e2)["rule"], "surgeon.move_lens.radiologist");
  // The observer may watch but not act.
  obs.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 12}});
  ASSERT_TRUE(obs.waitText([](const json& j) { return isError(j, "denied", 12); }));
  const json end = srv->inspect([](const server::Session& s) { return s.stateJson(0); });
  EXPECT_EQ((*userIn(end, "sur"))["lens"], (*userIn(after, "sur"))["lens"]);
  EXPECT_EQ((*userIn(end, "rad"))["lens"], (*userIn(after, "rad"))["lens"]);

  // Frames for every subscribed view. Once the server is idle (nothing dirty, nothing queued),
  // the last full-quality frame of each view shows the session's final state at the frame's
  // session time: it decodes to what the reference renders for that snapshot.
  for (int k = 0; k < 400; ++k) {
    const auto s = srv->stats();
    bool idle = s.pendingViews.empty();
    for (const auto& c : s.connections) idle = idle && c.pendingBytes == 0;
    if (idle) break;
    std::this_thread::sleep_for(50ms);
  }
  for (TestClient* c : {&rad, &sur, &obs}) {
    while (c->pump(300ms)) {
    }
  }
  ReferenceRenderer reference;
  auto check = [&](TestClient& c, server::ViewId view) {
    const Frame* f = nullptr;
    for (const auto& fr : c.frames) {
      if (fr.header.viewId == view && (fr.header.flags & protocol::kFrameFullQuality)) f = &fr;
    }
    ASSERT_NE(f, nullptr) << "no full-quality frame of view " << view;
    EXPECT_EQ(f->header.codec, protocol::Codec::Jpeg);
    const Image got = server::decodeJpeg(f->jpeg.data(), f->jpeg.size());
    ASSERT_EQ(got.width, f->header.width);
    const FrameSnapshot snap = srv->inspect(
        [&](const server::Session& s) { return s.snapshot(view, f->header.sessionTimeUs); });
    const Image want = reference.render(snap, srv->renderSettings(true)).image;
    const ImageMetrics m = compareImages(got, want);
    // JPEG q95 4:4:4 of a 32x32 volume rendering: measured about 46 dB here; 32 dB leaves room for
    // the ringing at the lens's hard edges without letting a wrong image (< 20 dB) through.
    EXPECT_GT(m.rgb.psnr, 32.0) << "view " << view << " rmse " << m.rgb.rmse;
    RecordProperty("psnr_view_" + std::to_string(view), std::to_string(m.rgb.psnr));
  };
  check(rad, 1);
  check(rad, 0);
  check(sur, 2);
  check(obs, 0);
  check(obs, 1);
  check(obs, 2);
  // The surgeon's frame reflects the radiologist's move: its view was re-rendered after seq 4.
  const Frame* last = nullptr;
  for (const auto& fr : obs.frames) {
    if (fr.header.viewId == 2) last = &fr;
  }
  ASSERT_NE(last, nullptr);
  EXPECT_GT(last->header.frameNumber, 1u);

  // The observer's bird's-eye frame shows both lenses with their interiors: it is nearer the
  // reference with them than the same snapshot without them (the context alone). Measured 46 dB
  // and 38 dB (the lenses cover a small part of the 32x32 frame); 4 dB apart is the floor.
  const Frame* bird = nullptr;
  for (const auto& fr : obs.frames) {
    if (fr.header.viewId == 0 && (fr.header.flags & protocol::kFrameFullQuality)) bird = &fr;
  }
  ASSERT_NE(bird, nullptr);
  const Image got = server::decodeJpeg(bird->jpeg.data(), bird->jpeg.size());
  const FrameSnapshot withLenses = srv->inspect(
      [&](const server::Session& s) { return s.snapshot(0, bird->header.sessionTimeUs); });
  EXPECT_EQ(withLenses.scene->findUser(server::kBirdseyeUserId)->showsLensesOf,
            (std::vector<std::string>{"rad", "sur"}));
  auto bare = std::make_shared<Scene>(*withLenses.scene);
  bare->findUser(server::kBirdseyeUserId)->showsLensesOf.clear();
  FrameSnapshot withoutLenses = withLenses;
  withoutLenses.scene = bare;
  const RenderSettings rs = srv->renderSettings(true);
  const double near = compareImages(got, reference.render(withLenses, rs).image).rgb.psnr;
  const double far = compareImages(got, reference.render(withoutLenses, rs).image).rgb.psnr;
  EXPECT_GT(near, far + 4.0) << "bird's-eye frame: " << near << " dB to the lensed reference, "
                             << far << " dB to the context alone";
  RecordProperty("birdseye_psnr_without_lenses", std::to_string(far));
}

TEST(ServerE2E, SlowReaderNeitherGrowsMemoryNorDelaysOthers) {
  auto srv = startServer();
  // A surgeon's client that subscribes and then never reads (a tiny receive buffer fills fast).
  const int stalled = rawWebSocket(srv->port(), 2048);
  ASSERT_GE(stalled, 0);
  rawWrite(stalled,
           wsTextFrame(R"({"type":"hello","protocol":1,"token":"token-surgeon-00000001"})"));
  rawWrite(stalled, wsTextFrame(R"({"type":"viewport","width":256,"height":256})"));
  rawWrite(stalled, wsTextFrame(R"({"type":"subscribe","views":["self","birdseye","rad"]})"));
  TestClient rad(srv->port());
  ASSERT_TRUE(rad.ok());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "subscribe"}, {"views", {"self"}}});
  std::size_t maxPending = 0;
  for (int i = 0; i < 40; ++i) {
    rad.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 0.5}}, {"seq", 100 + i}});
    // Each move reaches the radiologist as a frame carrying its seq, whatever the stalled client.
    ASSERT_TRUE(rad.waitFrame([&](const Frame& f) {
      return f.header.viewId == 1 && f.header.lastInputSeq >= 100 + i;
    })) << "move "
        << i;
    for (const auto& c : srv->stats().connections)
      maxPending = std::max(maxPending, c.pendingBytes);
  }
  const auto stats = srv->stats();
  // Bounded: one slot per subscribed view (3 frames of a 256x256 JPEG, well under 100 KB each)
  // plus at most max_queued_text_messages small texts.
  EXPECT_LT(maxPending, 3u * 100'000u + 256u * 4096u);
  std::uint64_t replaced = 0;
  for (const auto& c : stats.connections) replaced += c.framesReplaced;
  ::close(stalled);
  // The session carries on.
  rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 999}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 999); }));
  RecordProperty("frames_replaced", static_cast<int>(replaced));
}

TEST(ServerE2E, MemoryBudgetIsCheckedBeforeListening) {
  auto cfg = testConfig();
  cfg.memoryBudgetMb = 16;
  // 170^3 float samples: 18.7 MiB, over the budget.
  server::RenderServer big(cfg, server::builtinScene(170, 32),
                           [] { return std::make_unique<ReferenceRenderer>(); });
  try {
    big.start();
    ADD_FAILURE() << "a scene over memory_budget_mb was served";
  } catch (const server::ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "/memory_budget_mb: the scene's volumes take 19 MiB, over memory_budget_mb 16");
  }
  EXPECT_EQ(big.port(), 0);
  // Within the budget it serves.
  cfg.memoryBudgetMb = 20;
  server::RenderServer fits(cfg, server::builtinScene(170, 32),
                            [] { return std::make_unique<ReferenceRenderer>(); });
  fits.start();
  EXPECT_GT(fits.port(), 0);
}

TEST(ServerE2E, DisconnectMidFrameLeavesTheSessionIntact) {
  auto srv = startServer();
  const int fd = rawWebSocket(srv->port());
  ASSERT_GE(fd, 0);
  rawWrite(fd, wsTextFrame(R"({"type":"hello","protocol":1,"token":"token-surgeon-00000001"})"));
  rawWrite(fd, wsTextFrame(R"({"type":"viewport","width":128,"height":128})"));
  rawWrite(fd, wsTextFrame(R"({"type":"subscribe","views":["self"]})"));
  // Read until part of a binary message has arrived, then drop the connection in its middle.
  std::string got;
  char buf[512];
  while (got.find("LRFM") == std::string::npos) {
    pollfd p{fd, POLLIN, 0};
    ASSERT_GT(::poll(&p, 1, 20000), 0) << "no frame started";
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    ASSERT_GT(n, 0);
    got.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  TestClient sur(srv->port());
  ASSERT_TRUE(sur.ok());
  sur.hello("token-surgeon-00000001");
  sur.send({{"type", "subscribe"}, {"views", {"self"}}});
  sur.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1}}, {"seq", 5}});
  ASSERT_TRUE(sur.waitFrame(
      [](const Frame& f) { return f.header.viewId == 2 && f.header.lastInputSeq == 5; }));
  const auto vp =
      srv->inspect([](const server::Session& s) { return s.scene().findUser("sur")->viewport; });
  EXPECT_EQ(vp.width, 128);  // what the dropped connection set is kept
}

TEST(ServerE2E, BadInputIsAnsweredAndOthersCarryOn) {
  auto srv = startServer();
  TestClient rad(srv->port()), sur(srv->port());
  rad.hello("token-radiologist-0001");
  sur.hello("token-surgeon-00000001");
  rad.sendRaw("{not json");
  ASSERT_TRUE(rad.waitText([](const json& j) { return j.value("code", "") == "bad_json"; }));
  rad.sendRaw(R"({"type":"lens_pose","seq":7,"position":[0,0,0],"orientation":[3,0,0,0]})");
  const auto q = rad.waitText([](const json& j) { return isError(j, "bad_quaternion", 7); });
  ASSERT_TRUE(q);
  EXPECT_EQ((*q)["field"], "/orientation");
  rad.conn().sendBinary({1, 2, 3});
  ASSERT_TRUE(rad.waitText([](const json& j) { return j.value("code", "") == "bad_message"; }));
  rad.send({{"type", "hello"}, {"protocol", 1}, {"token", "x"}});
  ASSERT_TRUE(
      rad.waitText([](const json& j) { return j.value("code", "") == "already_authenticated"; }));
  // Still connected and working, and so is the surgeon.
  rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 8}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 8); }));
  sur.send({{"type", "sculpt"}, {"action", "undo"}, {"seq", 9}});
  ASSERT_TRUE(sur.waitText([](const json& j) { return isAck(j, 9); }));
}

TEST(ServerE2E, OversizedMessageClosesWith1009) {
  auto srv = startServer();
  TestClient c(srv->port());
  c.hello("token-radiologist-0001");
  c.sendRaw(std::string(srv->config().maxMessageBytes + 10, ' '));
  while (c.conn().open()) c.pump(100ms);
  EXPECT_EQ(c.conn().closeCode(), 1009);
  TestClient other(srv->port());  // the server is still there
  other.hello("token-surgeon-00000001");
}

TEST(ServerE2E, NothingBeforeHelloAndBadTokensAndTimeouts) {
  auto srv = startServer();
  {
    TestClient c(srv->port());
    c.send({{"type", "sculpt"}, {"action", "save"}});
    ASSERT_TRUE(
        c.waitText([](const json& j) { return j.value("code", "") == "not_authenticated"; }));
    while (c.conn().open()) c.pump(100ms);
    EXPECT_EQ(c.conn().closeCode(), 1008);
  }
  {
    TestClient c(srv->port());
    c.send({{"type", "hello"}, {"protocol", 1}, {"token", "wrong-token-0000000000"}});
    ASSERT_TRUE(c.waitText([](const json& j) { return j.value("code", "") == "bad_token"; }));
    while (c.conn().open()) c.pump(100ms);
    EXPECT_EQ(c.conn().closeCode(), 1008);
  }
  {
    TestClient c(srv->port());
    c.send({{"type", "hello"}, {"protocol", 2}, {"token", "token-radiologist-0001"}});
    ASSERT_TRUE(c.waitText([](const json& j) { return j.value("code", "") == "bad_version"; }));
  }
  {
    TestClient c(srv->port());  // says nothing: closed after auth_timeout_s (1 s here)
    ASSERT_TRUE(c.waitText([](const json& j) { return j.value("code", "") == "auth_timeout"; }));
    while (c.conn().open()) c.pump(100ms);
    EXPECT_EQ(c.conn().closeCode(), 1008);
  }
}

TEST(ServerE2E, FloodsAreThrottledNotQueued) {
  auto cfg = testConfig();
  cfg.rateMessagesPerS = 50;
  cfg.rateBurst = 20;
  auto srv = startServer(cfg);
  TestClient c(srv->port());
  c.hello("token-radiologist-0001");
  for (int i = 0; i < 400; ++i)
    c.send({{"type", "set_assignment"}, {"region", "focus"}, {"shading", i % 2 == 0}});
  ASSERT_TRUE(c.waitText([](const json& j) { return j.value("code", "") == "rate_limited"; }));
  std::uint64_t dropped = 0;
  for (const auto& s : srv->stats().connections) dropped += s.inputsDropped;
  EXPECT_GT(dropped, 0u);
  // Poses over the rate coalesce: the latest one is applied once tokens return.
  for (int i = 1; i <= 200; ++i) {
    c.send({{"type", "lens_pose"},
            {"position", {0, 0, static_cast<double>(i) * 0.1}},
            {"orientation", {1, 0, 0, 0}}});
  }
  bool reached = false;
  for (int k = 0; k < 200 && !reached; ++k) {
    std::this_thread::sleep_for(50ms);
    reached =
        srv->inspect([](const server::Session& s) {
          return s.scene().findUser("rad")->lens.solid.pose.position.z;
        }) ==
        200 *
            0.1;  // exactly the double the client sent (same expression, JSON round-trips doubles)
  }
  EXPECT_TRUE(reached);
  c.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 77}});
  std::this_thread::sleep_for(500ms);  // let the bucket refill so the save is not itself dropped
  c.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 78}});
  ASSERT_TRUE(c.waitText([](const json& j) { return isAck(j, 78); }));
}

TEST(ServerE2E, HostileHttpLeavesTheServerUp) {
  auto srv = startServer();
  auto expectAlive = [&] {
    TestClient c(srv->port());
    ASSERT_TRUE(c.ok());
    c.hello("token-observer-0000001");
  };
  {  // h2c: hung up, never 101
    const int fd = rawConnect(srv->port());
    rawWrite(fd, upgradeRequest("Upgrade: h2c\r\nHTTP2-Settings: AAMAAABkAARAAAAAAAIAAAAA\r\n"));
    const std::string r = rawReadAll(fd, 2000ms);
    EXPECT_EQ(r.find("101"), std::string::npos) << r;
    ::close(fd);
  }
  expectAlive();
  {  // an invalid Upgrade value
    const int fd = rawConnect(srv->port());
    rawWrite(fd, upgradeRequest(
                     "Upgrade: \x01\x02garbage, websocket\xff\r\nSec-WebSocket-Version: 13\r\n"));
    const std::string r = rawReadAll(fd, 2000ms);
    EXPECT_EQ(r.find("101"), std::string::npos) << r;
    ::close(fd);
  }
  expectAlive();
  {  // headers far beyond the header buffer
    const int fd = rawConnect(srv->port());
    rawWrite(
        fd, upgradeRequest("Upgrade: websocket\r\nX-Big: " + std::string(64 * 1024, 'a') + "\r\n"));
    rawReadAll(fd, 2000ms);
    ::close(fd);
  }
  expectAlive();
  {  // plain HTTP to a path that serves nothing
    const int fd = rawConnect(srv->port());
    rawWrite(fd, "GET /nothing-here HTTP/1.1\r\nHost: x\r\n\r\n");
    EXPECT_NE(rawReadAll(fd, 2000ms).find("404"), std::string::npos);
    ::close(fd);
  }
  expectAlive();
}

// The idle policy (ping_idle_s, hangup_idle_s): a peer that authenticates and then answers no
// PING is hung up; a client that answers them (lws answers PINGs with PONGs) stays.
TEST(ServerE2E, SilentPeerIsPingedThenHungUpWhileAnAnsweringClientStays) {
  auto cfg = testConfig();
  cfg.pingIdleS = 1;
  cfg.hangupIdleS = 3;
  auto srv = startServer(cfg);
  TestClient polite(srv->port());
  ASSERT_TRUE(polite.ok());
  polite.hello("token-observer-0000001");

  const int fd = rawWebSocket(srv->port());
  ASSERT_GE(fd, 0);
  rawWrite(
      fd,
      wsTextFrame(
          json{{"type", "hello"}, {"protocol", 1}, {"token", "token-surgeon-00000001"}}.dump()));
  // Server frames are unmasked: opcode in the low bits of byte 0, 7-bit length (126: 16-bit,
  // 127: 64-bit extended length) in byte 1.
  std::string stream;
  bool welcomed = false, pinged = false, hungUp = false;
  std::size_t at = 0;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < kWait) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 200) > 0) {
      char buf[4096];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) {
        hungUp = true;
        break;
      }
      stream.append(buf, static_cast<std::size_t>(n));
    }
    for (;;) {  // every complete frame received so far
      if (stream.size() < at + 2) break;
      const auto b = [&](std::size_t i) { return static_cast<unsigned char>(stream[at + i]); };
      std::size_t len = b(1) & 0x7f, head = 2;
      if (len == 126) {
        if (stream.size() < at + 4) break;
        len = (std::size_t(b(2)) << 8) | b(3);
        head = 4;
      } else if (len == 127) {
        if (stream.size() < at + 10) break;
        len = 0;
        for (int i = 0; i < 8; ++i) len = (len << 8) | b(2 + static_cast<std::size_t>(i));
        head = 10;
      }
      if (stream.size() < at + head + len) break;
      const int opcode = b(0) & 0x0f;
      if (opcode == 0x1 &&
          stream.substr(at + head, len).find("\"type\":\"welcome\"") != std::string::npos) {
        welcomed = true;
      }
      if (opcode == 0x9) pinged = true;
      at += head + len;
    }
  }
  ::close(fd);
  EXPECT_TRUE(welcomed) << "the silent peer authenticated before going quiet";
  EXPECT_TRUE(pinged) << "no PING after ping_idle_s";
  EXPECT_TRUE(hungUp) << "a peer that answers no PING was not hung up";
  // The answering client outlived the silent one's hang-up and is still served.
  EXPECT_TRUE(polite.conn().open());
  polite.send({{"type", "subscribe"}, {"views", {"birdseye"}}, {"seq", 9}});
  EXPECT_TRUE(polite.waitText(
      [](const json& j) { return j.value("type", "") == "ack" && j.value("seq", -1) == 9; }));
}

TEST(ServerE2E, OriginAllowListRefusesOtherOrigins) {
  auto cfg = testConfig();
  cfg.allowedOrigins = {"https://theatre.example"};
  auto srv = startServer(cfg);
  auto handshake = [&](const std::string& originHeader) {
    const int fd = rawConnect(srv->port());
    rawWrite(fd,
             upgradeRequest("Upgrade: websocket\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                            "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: lensroom.v1\r\n" +
                            originHeader));
    const std::string r = rawReadAll(fd, 1000ms);
    ::close(fd);
    return r.substr(0, r.find("\r\n"));
  };
  EXPECT_NE(handshake("Origin: https://theatre.example\r\n").find(" 101 "), std::string::npos);
  EXPECT_EQ(handshake("Origin: https://elsewhere.example\r\n").find(" 101 "), std::string::npos);
  EXPECT_EQ(handshake("").find(" 101 "), std::string::npos);  // no Origin at all
  // The real client sends its host as Origin: refused here too, and the server stays up.
  std::string err;
  client::WsOptions o;
  o.port = srv->port();
  EXPECT_FALSE(client::WsConnection::connect(o, kWait, &err));
  EXPECT_NE(handshake("Origin: https://theatre.example\r\n").find(" 101 "), std::string::npos);
}

TEST(ServerE2E, ConfiguredAuthorityRuleIsEnforcedAndAnnounced) {
  auto cfg = testConfig();
  cfg.authorityRules = server::authorityRulesFromJson(JsonReader(json::parse(R"([
    {"actor":"radiologist","action":"take_control","target":"surgeon","effect":"deny",
     "why":"in this theatre the surgeon keeps the lens"}])"),
                                                                 "/authority"));
  auto srv = startServer(cfg);
  TestClient rad(srv->port());
  const json w = rad.hello("token-radiologist-0001");
  bool announced = false;
  for (const auto& r : w["authority"]) {
    announced =
        announced || (r["rule"] == "radiologist.take_control.surgeon" && r["effect"] == "deny");
  }
  EXPECT_TRUE(announced) << w["authority"].dump();
  rad.send({{"type", "take_control"}, {"target", "sur"}, {"seq", 1}});
  const auto e = rad.waitText([](const json& j) { return isError(j, "denied", 1); });
  ASSERT_TRUE(e);
  EXPECT_EQ((*e)["rule"], "radiologist.take_control.surgeon");
  EXPECT_NE((*e)["message"].get<std::string>().find("surgeon keeps the lens"), std::string::npos);
  EXPECT_FALSE(srv->inspect([](const server::Session& s) { return s.controllerOf("sur"); }));
}

// The image (or band of it: a full-quality frame comes in bands) a renderer returns.
Image blankImage(const FrameSnapshot& s, const RenderSettings& st) {
  const Viewport size = imageSize(s.viewport, st.resolutionScale);
  return Image(size.width, (st.rowEnd == 0 ? size.height : st.rowEnd) - st.rowBegin);
}

// A renderer that counts frames (their first bands): the scheduling tests need no pixels.
class CountingRenderer final : public Renderer {
 public:
  explicit CountingRenderer(std::atomic<int>* n) : n_(n) {}
  std::string name() const override { return "counting"; }
  RenderResult render(const FrameSnapshot& s, const RenderSettings& st) override {
    if (st.rowBegin == 0) ++*n_;
    RenderResult r;
    r.image = blankImage(s, st);
    return r;
  }

 private:
  std::atomic<int>* n_;
};

// Resident memory of this process (server, its threads and the test clients), from /proc.
std::size_t residentBytes() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0)
      return static_cast<std::size_t>(std::stoull(line.substr(6))) * 1024;
  }
  return 0;
}

// Frames of seeded noise: JPEG cannot compress them (about 100 KB at 192x192), so a queue of
// them would show in resident memory at once, and they cost no raycasting.
class NoiseRenderer final : public Renderer {
 public:
  std::string name() const override { return "noise"; }
  RenderResult render(const FrameSnapshot& s, const RenderSettings& st) override {
    RenderResult r;
    r.image = blankImage(s, st);
    for (auto& b : r.image.rgba) {
      state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;  // Knuth's LCG, fixed seed
      b = static_cast<std::uint8_t>(state_ >> 56);
    }
    return r;
  }

 private:
  std::uint64_t state_ = 12345;
};

TEST(ServerE2E, SlowReaderKeepsResidentMemoryFlatWhileOthersMove) {
  auto cfg = testConfig();
  cfg.interactiveScale = 1.0;  // every frame full size
  auto srv = startServer(cfg, [] { return std::make_unique<NoiseRenderer>(); });
  // A surgeon's client that subscribes to three views and never reads.
  const int stalled = rawWebSocket(srv->port(), 2048);
  ASSERT_GE(stalled, 0);
  rawWrite(stalled,
           wsTextFrame(R"({"type":"hello","protocol":1,"token":"token-surgeon-00000001"})"));
  rawWrite(stalled, wsTextFrame(R"({"type":"subscribe","views":["self","birdseye","rad"]})"));
  TestClient rad(srv->port()), obs(srv->port());
  rad.hello("token-radiologist-0001");
  obs.hello("token-observer-0000001");
  rad.send({{"type", "trace"}, {"enabled", false}});
  rad.send({{"type", "viewport"}, {"width", 192}, {"height", 192}});
  rad.send({{"type", "subscribe"}, {"views", {"self"}}});
  obs.send({{"type", "subscribe"}, {"views", {"rad"}}});
  // The radiologist moves back and forth; both others get every move as a frame carrying its seq.
  int seq = 100;
  auto moves = [&](int n) {
    for (int i = 0; i < n; ++i, ++seq) {
      rad.send({{"type", "lens_nudge"},
                {"translate_mm", {0, 0, (seq % 2 == 0) ? 0.5 : -0.5}},
                {"seq", seq}});
      const int want = seq;
      ASSERT_TRUE(rad.waitFrame([&](const Frame& f) {
        return f.header.viewId == 1 && f.header.lastInputSeq >= want;
      })) << "move "
          << seq;
      rad.frames.clear();
      rad.texts.clear();
    }
    // The observer watches the radiologist's view move on.
    ASSERT_TRUE(obs.waitFrame([](const Frame& f) { return f.header.viewId == 1; }));
    // Take everything it was sent (the test's own client must not be what grows).
    while (obs.pump(std::chrono::milliseconds(0))) {
    }
    obs.frames.clear();
    obs.texts.clear();
  };
  moves(60);  // warm-up: allocator pools, lws buffers, the stalled socket's buffers fill
  const std::size_t base = residentBytes();
  std::size_t peak = base;
  for (int round = 0; round < 8; ++round) {
    moves(40);
    peak = std::max(peak, residentBytes());
  }
  const auto stats = srv->stats();
  std::uint64_t replaced = 0;
  for (const auto& c : stats.connections) replaced += c.framesReplaced;
  ::close(stalled);
  RecordProperty("rss_base_kib", static_cast<int>(base / 1024));
  RecordProperty("rss_growth_kib", static_cast<int>((peak - base) / 1024));
  // The stalled client's frames were replaced in its slots, not queued.
  EXPECT_GT(replaced, 0u) << "the stalled client's slots were never replaced";
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // Sanitizers keep freed memory in quarantine (ASan) or shadow it (TSan): RSS grows with every
  // allocation there, leak or not, so only the release build holds the bound.
  (void)peak;
#else
  // 320 frames of about 100 KB later: a queue of the stalled client's frames would hold 30 MB
  // (measured: the test's own observer, when it left its inbox unread, grew it by 29.5 MB); the
  // slots (three frames) and malloc's per-thread arenas stay under 12 MiB (measured 0-1 MiB).
  EXPECT_LT(peak - base, 12u << 20)
      << "resident memory grew from " << base / 1024 << " KiB to " << peak / 1024 << " KiB";
#endif
}

TEST(ServerE2E, StaticSceneCostsNoRendersAndMovesRefine) {
  std::atomic<int> renders{0};
  // A render thread that picks a job up later than the refine delay after the input renders it at
  // full quality at once (nothing is moving any more): 1 s keeps a loaded or sanitized run from
  // skipping the interactive frame this test is about.
  auto cfg = testConfig();
  cfg.refineDelayMs = 1000;
  auto srv = startServer(cfg, [&] { return std::make_unique<CountingRenderer>(&renders); });
  TestClient c(srv->port());
  c.hello("token-radiologist-0001");
  c.send({{"type", "trace"}, {"enabled", false}, {"seq", 1}});
  c.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 2}});
  ASSERT_TRUE(c.waitFrame([](const Frame& f) { return f.header.viewId == 1; }));
  // Nothing changes: no frame arrives however long we wait, and the render count stays.
  const int settled = renders.load();
  EXPECT_FALSE(c.waitFrame([](const Frame&) { return true; }, 800ms));
  EXPECT_EQ(renders.load(), settled);
  // A move renders at interactive quality (half size), then refines to full quality.
  c.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1}}, {"seq", 3}});
  const auto fast = c.waitFrame([](const Frame& f) { return f.header.lastInputSeq == 3; });
  ASSERT_TRUE(fast);
  EXPECT_EQ(fast->header.flags & protocol::kFrameFullQuality, 0u);
  EXPECT_EQ(fast->header.width, 16);
  const auto full = c.waitFrame(
      [](const Frame& f) { return (f.header.flags & protocol::kFrameFullQuality) != 0; });
  ASSERT_TRUE(full);
  EXPECT_EQ(full->header.width, 32);
  EXPECT_EQ(full->header.lastInputSeq, 3);
  // Refined once; then nothing more renders.
  const int refined = renders.load();
  EXPECT_FALSE(c.waitFrame([](const Frame&) { return true; }, 500ms));
  EXPECT_EQ(renders.load(), refined);
}

// A renderer that takes 2 ms per row of a full-quality frame, paints row y of every image with
// the value y, and keeps a log of what it drew. While `holdBands` is set it holds each of the
// radiologist's full-quality bands after the first until the test releases it.
class BandRenderer final : public Renderer {
 public:
  struct Draw {
    std::string user;
    bool full;
    int rowBegin, rowEnd;
  };
  struct Log {
    std::mutex mutex;
    std::condition_variable changed;
    std::vector<Draw> draws;
    bool holdBands = false, holding = false;
    int released = 0, held = 0;
  };
  explicit BandRenderer(std::shared_ptr<Log> log) : log_(std::move(log)) {}
  std::string name() const override { return "bands"; }
  RenderResult render(const FrameSnapshot& s, const RenderSettings& st) override {
    const bool full = st.resolutionScale == 1.0;
    const Viewport size = imageSize(s.viewport, st.resolutionScale);
    const int end = st.rowEnd == 0 ? size.height : st.rowEnd;
    {
      std::unique_lock<std::mutex> lock(log_->mutex);
      if (full && s.userId == "rad" && st.rowBegin > 0 && log_->holdBands) {
        const int mine = ++log_->held;
        log_->holding = true;
        log_->changed.notify_all();
        log_->changed.wait(lock, [&] { return !log_->holdBands || log_->released >= mine; });
        log_->holding = false;
      }
      log_->draws.push_back({s.userId, full, st.rowBegin, end});
      log_->changed.notify_all();
    }
    if (full) std::this_thread::sleep_for(std::chrono::milliseconds(2 * (end - st.rowBegin)));
    RenderResult r;
    r.image = blankImage(s, st);
    for (int y = 0; y < r.image.height; ++y) {
      for (int x = 0; x < r.image.width; ++x) {
        std::uint8_t* px = r.image.pixel(x, y);
        px[0] = px[1] = px[2] = static_cast<std::uint8_t>(st.rowBegin + y);
        px[3] = 255;
      }
    }
    r.stats.ms = full ? 2.0 * (end - st.rowBegin) : 0.1;
    return r;
  }

 private:
  std::shared_ptr<Log> log_;
};

// A full-quality frame (here 200 ms of rendering) is drawn in bands, and a view that moves
// meanwhile gets its frame between two bands, so it waits for a band, not for the whole frame;
// the bands make up the very image drawn whole. Each band is held until the surgeon's next move
// is applied, so what comes between is the scheduler's choice, not this machine's timing.
TEST(ServerE2E, AFullQualityFrameComesInBandsBetweenAMovingViewsFrames) {
  auto log = std::make_shared<BandRenderer::Log>();
  auto cfg = testConfig();
  cfg.stillCodec = server::ServerConfig::StillCodec::Png;
  cfg.refineDelayMs = 5000;  // the surgeon's view stays interactive while the test runs
  auto srv = startServer(cfg, [log] { return std::make_unique<BandRenderer>(log); });
  TestClient rad(srv->port()), sur(srv->port());
  rad.hello("token-radiologist-0001");
  sur.hello("token-surgeon-00000001");
  for (TestClient* c : {&rad, &sur}) {
    c->send({{"type", "viewport"}, {"width", 40}, {"height", 100}});
    c->send({{"type", "trace"}, {"enabled", false}});
    c->send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
    ASSERT_TRUE(c->waitText([](const json& j) { return isAck(j, 1); }));
  }
  // Both views settle at full quality first.
  for (TestClient* c : {&rad, &sur}) {
    ASSERT_TRUE(c->waitFrame([](const Frame& f) {
      return (f.header.flags & protocol::kFrameFullQuality) && f.header.height == 100;
    }));
  }
  std::size_t before = 0;
  {
    std::lock_guard<std::mutex> lock(log->mutex);
    before = log->draws.size();
    log->holdBands = true;
  }
  rad.send({{"type", "set_assignment"}, {"region", "focus"}, {"mode", "slice"}, {"seq", 2}});
  auto isStill = [](const Frame& f) {
    return (f.header.flags & protocol::kFrameFullQuality) && f.header.lastInputSeq == 2;
  };
  std::optional<Frame> still;
  for (int k = 0; k < 100 && !still; ++k) {
    {
      std::unique_lock<std::mutex> lock(log->mutex);
      if (!log->changed.wait_for(lock, 200ms, [&] { return log->holding; })) {
        lock.unlock();
        still = rad.waitFrame(isStill, 10ms);
        continue;
      }
    }
    // The surgeon's frame drawn between the last two bands has come (its slot is free again);
    // the surgeon moves, and the move is applied before the next band is let go.
    if (k > 0) {
      ASSERT_TRUE(sur.waitFrame([&](const Frame& f) { return f.header.lastInputSeq >= 99 + k; }))
          << "no surgeon's frame between bands " << k << " and " << k + 1;
    }
    sur.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 0.1}}, {"seq", 100 + k}});
    sur.send({{"type", "trace"}, {"enabled", false}, {"seq", 1000 + k}});
    ASSERT_TRUE(sur.waitText([&](const json& j) { return isAck(j, 1000 + k); }));
    {
      std::lock_guard<std::mutex> lock(log->mutex);
      ++log->released;
    }
    log->changed.notify_all();
    still = rad.waitFrame(isStill, 1ms);
  }
  if (!still) still = rad.waitFrame(isStill);
  ASSERT_TRUE(still) << "no full-quality frame of the radiologist's change";
  const Image got = server::decodePng(still->jpeg.data(), still->jpeg.size());
  ASSERT_EQ(got.height, 100);
  for (int y = 0; y < got.height; ++y) EXPECT_EQ(got.pixel(7, y)[0], y) << "row " << y;
  std::lock_guard<std::mutex> lock(log->mutex);
  log->holdBands = false;
  log->changed.notify_all();
  // The radiologist's bands, in order, cover the rows once.
  int next = 0, bands = 0, between = 0;
  bool surgeonSinceBand = false;
  std::string seen;
  for (std::size_t i = before; i < log->draws.size(); ++i) {
    const auto& d = log->draws[i];
    seen += d.user + (d.full ? " full " : " interactive ") + std::to_string(d.rowBegin) + ".." +
            std::to_string(d.rowEnd) + "\n";
    if (next == 100) continue;
    if (d.user == "rad" && d.full) {
      EXPECT_EQ(d.rowBegin, next);
      next = d.rowEnd;
      between += bands > 0 && surgeonSinceBand;
      surgeonSinceBand = false;
      ++bands;
    } else if (d.user == "sur") {
      surgeonSinceBand = true;
    }
  }
  EXPECT_EQ(next, 100);
  EXPECT_GE(bands, 4) << "200 ms of rendering in bands of about 30 ms\n" << seen;
  // The surgeon's first move comes while the second band is drawn: from then on, a surgeon's
  // frame between every two bands.
  EXPECT_EQ(between, bands - 2) << seen;
}

// A view that moves while its full-quality frame is part-drawn gives that frame up: what comes
// next shows the move, at interactive quality, and the stale still never arrives.
TEST(ServerE2E, APartDrawnFullQualityFrameIsDroppedWhenItsViewMoves) {
  auto log = std::make_shared<BandRenderer::Log>();
  auto srv = startServer(testConfig(), [log] { return std::make_unique<BandRenderer>(log); });
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "viewport"}, {"width", 40}, {"height", 100}});
  rad.send({{"type", "trace"}, {"enabled", false}});
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  ASSERT_TRUE(rad.waitFrame([](const Frame& f) {
    return (f.header.flags & protocol::kFrameFullQuality) && f.header.height == 100;
  }));
  {
    std::lock_guard<std::mutex> lock(log->mutex);
    log->holdBands = true;
  }
  rad.send({{"type", "set_assignment"}, {"region", "focus"}, {"mode", "slice"}, {"seq", 2}});
  {
    std::unique_lock<std::mutex> lock(log->mutex);
    ASSERT_TRUE(log->changed.wait_for(lock, 10s, [&] { return log->holding; }));
  }
  // The move is applied (the ack of the message after it says so) while the band is held.
  rad.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1}}, {"seq", 3}});
  rad.send({{"type", "trace"}, {"enabled", false}, {"seq", 4}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 4); }));
  {
    std::lock_guard<std::mutex> lock(log->mutex);
    log->holdBands = false;
  }
  log->changed.notify_all();
  const auto next = rad.waitFrame([](const Frame& f) { return f.header.lastInputSeq >= 2; });
  ASSERT_TRUE(next);
  EXPECT_GE(next->header.lastInputSeq, 3) << "the part-drawn frame of seq 2 was sent";
  EXPECT_EQ(next->header.flags & protocol::kFrameFullQuality, 0u);
  const auto full = rad.waitFrame(
      [](const Frame& f) { return (f.header.flags & protocol::kFrameFullQuality) != 0; });
  ASSERT_TRUE(full) << "the view refines once it stops";
  EXPECT_GE(full->header.lastInputSeq, 3);
}

// Stills for diagnostic reading (frames.still_codec): full-quality frames lossless PNG (the
// reference's exact pixels) or JPEG at quality 100 with 4:4:4, while moving frames stay JPEG at
// the configured quality.
TEST(ServerE2E, StillCodecEncodesFullQualityFramesAsConfigured) {
  using S = server::ServerConfig::StillCodec;
  for (const S codec : {S::Png, S::Jpeg100}) {
    SCOPED_TRACE(server::stillCodecName(codec));
    auto cfg = testConfig();
    cfg.jpegQuality = 70;
    cfg.jpegSubsample = true;
    cfg.stillCodec = codec;
    cfg.refineDelayMs = 300;
    auto srv = startServer(cfg);
    TestClient c(srv->port());
    c.hello("token-radiologist-0001");
    c.send({{"type", "trace"}, {"enabled", false}, {"seq", 1}});
    c.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 2}});
    c.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1}}, {"seq", 3}});
    const auto moving = c.waitFrame([](const Frame& f) {
      return f.header.lastInputSeq == 3 && !(f.header.flags & protocol::kFrameFullQuality);
    });
    ASSERT_TRUE(moving) << "no interactive frame after the move";
    EXPECT_EQ(moving->header.codec, protocol::Codec::Jpeg);
    EXPECT_EQ(moving->header.quality, 70);
    const auto still = c.waitFrame([](const Frame& f) {
      return f.header.lastInputSeq == 3 && (f.header.flags & protocol::kFrameFullQuality);
    });
    ASSERT_TRUE(still) << "no full-quality frame after the move";
    const FrameSnapshot snap = srv->inspect(
        [&](const server::Session& s) { return s.snapshot(1, still->header.sessionTimeUs); });
    const Image want = ReferenceRenderer().render(snap, srv->renderSettings(true)).image;
    if (codec == S::Png) {
      EXPECT_EQ(still->header.codec, protocol::Codec::Png);
      EXPECT_EQ(still->header.quality, 0);
      const Image got = server::decodePng(still->jpeg.data(), still->jpeg.size());
      EXPECT_EQ(got.width, want.width);
      EXPECT_EQ(got.rgba, want.rgba) << "a PNG still is the renderer's exact image";
    } else {
      EXPECT_EQ(still->header.codec, protocol::Codec::Jpeg);
      EXPECT_EQ(still->header.quality, 100);
      client::JpegDecoder decoder;
      client::DecodedImage got;
      std::string why;
      ASSERT_TRUE(decoder.decode(still->jpeg.data(), still->jpeg.size(), got, &why, want.width,
                                 want.height))
          << why;
      EXPECT_FALSE(got.chromaSubsampled) << "quality 100 stills are 4:4:4";
      Image im(got.width, got.height);
      im.rgba = got.rgba;
      // q100 4:4:4 of this 32x32 rendering: measured 57.6 dB.
      const ImageMetrics m = compareImages(im, want);
      EXPECT_GT(m.rgb.psnr, 50.0) << "rmse " << m.rgb.rmse;
      RecordProperty("jpeg100_psnr_db", std::to_string(m.rgb.psnr));
    }
  }
}

}  // namespace
}  // namespace lensroom::test
