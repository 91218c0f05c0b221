// The authority rules and per-user limits against a real server on a socket, tried as an outside
// client would from protocol/README.md alone: control that outlives its holder, a token used
// twice, errors that echo, floods over the rate, connections that never authenticate, and the
// audit log an operator reads.
#include <mutex>
#include <thread>

#include "server/audit.h"
#include "tests/server/ws_test_util.h"

namespace lensroom::test {
namespace {

using nlohmann::json;

bool isAck(const json& j, std::int64_t seq) {
  return j.value("type", "") == "ack" && j.value("seq", -1) == seq;
}

json userState(const json& state, const std::string& id) {
  for (const auto& u : state.at("users")) {
    if (u.at("id") == id) return u;
  }
  return json();
}

// The newest state a client holds for user `id`, after pumping for a while.
json latestUser(TestClient& c, const std::string& id, std::chrono::milliseconds settle = 300ms) {
  const auto end = std::chrono::steady_clock::now() + settle;
  while (std::chrono::steady_clock::now() < end) c.pump(50ms);
  for (auto it = c.texts.rbegin(); it != c.texts.rend(); ++it) {
    if (it->value("type", "") == "state") return userState(*it, id);
    if (it->value("type", "") == "welcome") return userState(it->at("state"), id);
  }
  return json();
}

TEST(AuthorityE2E, ControlEndsAfterTheGraceWhenItsHolderIsGone) {
  auto cfg = testConfig();
  cfg.sessionLimits.controlGraceUs = 1'500'000;
  auto srv = startServer(cfg);
  TestClient sur(srv->port());
  sur.hello("token-surgeon-00000001");
  {
    TestClient rad(srv->port());
    rad.hello("token-radiologist-0001");
    rad.send({{"type", "take_control"}, {"target", "sur"}, {"seq", 1}});
    rad.send({{"type", "lock"}, {"target", "sur"}, {"depth_only", true}, {"seq", 2}});
    ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 2); }));
    // A reconnect within the grace keeps the control: drop, come back at once, wait past it.
    rad.conn().close();
  }
  {
    TestClient rad(srv->port());
    rad.hello("token-radiologist-0001");
    std::this_thread::sleep_for(2500ms);
    EXPECT_EQ(srv->inspect([](const server::Session& s) { return s.controllerOf("sur"); }), "rad");
    EXPECT_TRUE(srv->inspect([](const server::Session& s) { return s.depthOnly("sur"); }));
  }
  // Gone for good: after the grace, control and locks end, and every client is told.
  bool ended = false;
  for (int i = 0; i < 100 && !ended; ++i) {
    std::this_thread::sleep_for(100ms);
    ended =
        !srv->inspect([](const server::Session& s) { return s.controllerOf("sur").has_value(); });
  }
  ASSERT_TRUE(ended);
  EXPECT_FALSE(srv->inspect([](const server::Session& s) { return s.depthOnly("sur"); }));
  const json u = latestUser(sur, "sur", 500ms);
  EXPECT_TRUE(u.at("controller").is_null()) << u.dump();
  EXPECT_FALSE(u.at("locks").at("depth_only").get<bool>());
  // The surgeon moves across the former lock.
  sur.send({{"type", "lens_nudge"}, {"translate_mm", {3, 0, 0}}, {"seq", 9}});
  sur.pump(500ms);
  for (const auto& t : sur.texts) EXPECT_NE(t.value("code", ""), "dof_locked") << t.dump();
}

// The meeting's lens and copy messages under control and locks, over the socket: a controller
// resizes the surgeon's lens and copies its own lens and rendering onto it; a lock fixes the
// size; the surgeon cannot copy onto the radiologist's lens.
TEST(AuthorityE2E, LensShapeAndCopyLensFollowControlAndLocks) {
  auto srv = startServer();
  TestClient rad(srv->port()), sur(srv->port());
  rad.hello("token-radiologist-0001");
  sur.hello("token-surgeon-00000001");
  auto isError = [](const json& j, std::int64_t seq, const char* code) {
    return j.value("type", "") == "error" && j.value("seq", -1) == seq &&
           j.value("code", "") == code;
  };
  rad.send({{"type", "lens_shape"}, {"target", "sur"}, {"size_mm", {9, 9, 9}}, {"seq", 1}});
  ASSERT_TRUE(rad.waitText([&](const json& j) { return isError(j, 1, "not_in_control"); }));
  rad.send({{"type", "take_control"}, {"target", "sur"}, {"seq", 2}});
  rad.send({{"type", "lens_shape"},
            {"target", "sur"},
            {"shape", "box"},
            {"size_mm", {9, 9, 9}},
            {"seq", 3}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 3); }));
  json u = latestUser(sur, "sur");
  EXPECT_EQ(u["lens"]["shape"], "box") << "every client sees the new shape";
  EXPECT_EQ(u["lens"]["size"], json({9.0, 9.0, 9.0}));
  // Locked (depth only): the size is fixed.
  rad.send({{"type", "lock"}, {"target", "sur"}, {"depth_only", true}, {"seq", 4}});
  rad.send({{"type", "lens_shape"}, {"target", "sur"}, {"size_mm", {12, 12, 12}}, {"seq", 5}});
  const auto locked = rad.waitText([&](const json& j) { return isError(j, 5, "dof_locked"); });
  ASSERT_TRUE(locked);
  EXPECT_EQ((*locked)["field"], "/size_mm");
  rad.send({{"type", "lock"}, {"target", "sur"}, {"depth_only", false}, {"seq", 6}});
  // Copy with the assignment: the surgeon's lens and focus rendering become the radiologist's.
  rad.send({{"type", "set_assignment"}, {"region", "focus"}, {"mode", "slice"}, {"seq", 7}});
  rad.send({{"type", "copy_lens"}, {"target", "sur"}, {"assignment", true}, {"seq", 8}});
  ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 8); }));
  const json r = latestUser(sur, "rad");
  u = latestUser(sur, "sur");
  EXPECT_EQ(u["lens"]["position"], r["lens"]["position"]);
  EXPECT_EQ(u["lens"]["shape"], r["lens"]["shape"]);
  EXPECT_EQ(u["regions"]["focus"]["mode"], "slice");
  // The surgeon may not do the same to the radiologist.
  sur.send({{"type", "copy_lens"}, {"target", "rad"}, {"seq", 9}});
  ASSERT_TRUE(sur.waitText([&](const json& j) { return isError(j, 9, "denied"); }));
}

TEST(AuthorityE2E, ASecondConnectionOfAUserReplacesTheFirst) {
  auto srv = startServer();
  TestClient first(srv->port());
  first.hello("token-surgeon-00000001");
  TestClient second(srv->port());
  second.hello("token-surgeon-00000001");
  // The older connection is told why and closed with the documented code.
  ASSERT_TRUE(first.waitText([](const json& j) { return j.value("code", "") == "replaced"; }));
  while (first.conn().open()) first.pump(100ms);
  EXPECT_EQ(first.conn().closeCode(), protocol::kCloseReplaced);
  // The newer one is served, and the user counts as connected once, after the old one is gone.
  second.send({{"type", "lens_nudge"}, {"translate_mm", {1, 0, 0}}, {"seq", 5}});
  second.send({{"type", "sculpt"}, {"action", "save"}, {"seq", 6}});
  ASSERT_TRUE(second.waitText([](const json& j) { return isAck(j, 6); }));
  EXPECT_TRUE(latestUser(second, "sur").at("connected").get<bool>());
  std::size_t served = 0;
  for (const auto& c : srv->stats().connections) served += c.userId == "sur" ? 1 : 0;
  EXPECT_EQ(served, 1u);
}

TEST(AuthorityE2E, ErrorsQuoteAShortPrefixOnly) {
  auto srv = startServer();
  TestClient c(srv->port());
  c.hello("token-radiologist-0001");
  const std::string name(60000, 'n');
  c.sendRaw(R"({"type":"lens_nudge","translate_mm":[1,0,0],")" + name + R"(":1,"seq":3})");
  c.sendRaw(R"({"type":"set_assignment","region":"focus","dataset":")" + std::string(250, 'd') +
            R"(","seq":4})");
  c.sendRaw(R"({"type":")" + std::string(30000, 't') + R"(","seq":5})");
  for (int seq : {3, 4, 5}) {
    const auto e = c.waitText(
        [&](const json& j) { return j.value("type", "") == "error" && j.value("seq", -1) == seq; });
    ASSERT_TRUE(e) << seq;
    EXPECT_LT(e->dump().size(), 700u) << e->dump().substr(0, 300);
  }
}

TEST(AuthorityE2E, MessagesOverTheRateAreNotParsed) {
  auto cfg = testConfig();
  cfg.rateMessagesPerS = 20;
  cfg.rateBurst = 10;
  auto srv = startServer(cfg);
  TestClient c(srv->port());
  c.hello("token-radiologist-0001");
  const std::string big = R"({"type":"set_assignment","region":"focus","shading":true,"pad":")" +
                          std::string(30000, 'x') + "\"}";
  for (int i = 0; i < 300; ++i) c.sendRaw(big);
  ASSERT_TRUE(c.waitText([](const json& j) { return j.value("code", "") == "rate_limited"; }));
  // Every message is parsed (within the rate), dropped, or the one still held.
  std::uint64_t parsed = 0, dropped = 0;
  for (int i = 0; i < 200 && parsed + dropped < 299; ++i) {
    std::this_thread::sleep_for(50ms);
    parsed = dropped = 0;
    for (const auto& s : srv->stats().connections) {
      parsed += s.inputsParsed;
      dropped += s.inputsDropped;
    }
  }
  EXPECT_GE(parsed + dropped, 299u);
  // The burst and what the rate refilled while they arrived, plus one held message per tick at
  // most: far fewer parses than messages.
  EXPECT_LT(parsed, 150u);
  EXPECT_GT(dropped, 100u);
}

TEST(AuthorityE2E, ConnectionsBeforeAuthenticationAreCapped) {
  auto cfg = testConfig();
  cfg.authTimeoutS = 30;
  cfg.maxUnauthenticatedPerAddress = 3;
  auto srv = startServer(cfg);
  std::vector<int> fds;
  for (int i = 0; i < 3; ++i) {
    fds.push_back(rawWebSocket(srv->port()));
    ASSERT_GE(fds.back(), 0);
  }
  // The fourth silent connection from this address is closed at once (1013, try again later)...
  const int extra = rawWebSocket(srv->port());
  if (extra >= 0) {
    const std::string got = rawReadAll(extra, 2000ms);
    ASSERT_GE(got.size(), 4u);
    EXPECT_EQ(static_cast<unsigned char>(got[0]), 0x88u);  // a close frame
    EXPECT_EQ((static_cast<unsigned char>(got[2]) << 8) | static_cast<unsigned char>(got[3]), 1013);
    ::close(extra);
  }
  // ... while a user who authenticates is served.
  for (int fd : fds) ::close(fd);
  std::this_thread::sleep_for(300ms);
  TestClient c(srv->port());
  EXPECT_FALSE(c.hello("token-radiologist-0001").is_null());
}

std::mutex gAuditMutex;
std::vector<std::string> gAudit;
void captureAudit(const std::string& line) {
  std::lock_guard<std::mutex> lock(gAuditMutex);
  gAudit.push_back(line);
}
std::vector<std::string> auditLines(const std::string& event) {
  std::lock_guard<std::mutex> lock(gAuditMutex);
  std::vector<std::string> out;
  for (const auto& l : gAudit) {
    if (l.find(" " + event + " ") != std::string::npos) out.push_back(l);
  }
  return out;
}

TEST(AuthorityE2E, TheAuditLogNamesPeerAndUserNeverTheToken) {
  server::setAuditSink(captureAudit);
  {
    auto srv = startServer();
    TestClient rad(srv->port());
    rad.hello("token-radiologist-0001");
    TestClient sur(srv->port());
    sur.hello("token-surgeon-00000001");
    rad.send({{"type", "take_control"}, {"target", "sur"}, {"seq", 1}});
    rad.send({{"type", "lock"}, {"target", "sur"}, {"depth_only", true}, {"seq", 2}});
    ASSERT_TRUE(rad.waitText(
        [](const json& j) { return isAck(j, 2); }));  // locked before the surgeon moves
    sur.send({{"type", "lens_nudge"}, {"translate_mm", {5, 0, 0}}, {"seq", 3}});
    ASSERT_TRUE(sur.waitText([](const json& j) { return j.value("code", "") == "dof_locked"; }));
    rad.send({{"type", "release_control"}, {"target", "sur"}, {"seq", 4}});
    ASSERT_TRUE(rad.waitText([](const json& j) { return isAck(j, 4); }));
    TestClient bad(srv->port());
    bad.send({{"type", "hello"}, {"protocol", 1}, {"token", "token-nobody-000000001"}});
    ASSERT_TRUE(bad.waitText([](const json& j) { return j.value("code", "") == "bad_token"; }));
    sur.conn().close();
    std::this_thread::sleep_for(300ms);
  }
  server::setAuditSink(nullptr);
  ASSERT_GE(auditLines("connect").size(), 3u);
  const auto auth = auditLines("auth");
  ASSERT_EQ(auth.size(), 2u);
  EXPECT_NE(auth[0].find("peer=127.0.0.1"), std::string::npos) << auth[0];
  EXPECT_NE(auth[0].find("user=rad"), std::string::npos) << auth[0];
  EXPECT_EQ(auditLines("auth_failed").size(), 1u);
  EXPECT_EQ(auditLines("take_control").size(), 1u);
  EXPECT_EQ(auditLines("lock").size(), 1u);
  EXPECT_EQ(auditLines("release_control").size(), 1u);
  const auto refused = auditLines("refused");
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_NE(refused[0].find("rule=surgeon.move_lens.self"), std::string::npos) << refused[0];
  EXPECT_GE(auditLines("disconnect").size(), 1u);
  std::lock_guard<std::mutex> lock(gAuditMutex);
  for (const auto& l : gAudit) {
    EXPECT_EQ(l.find("token-"), std::string::npos) << l;
  }
}

}  // namespace
}  // namespace lensroom::test
