// The authority gate: every effect of every input is authorised, and locks hold exactly, whatever
// sequence of valid messages an outside client sends. Each case was found by trying the protocol
// as an outside client would; each fails on a session that checks only a message's own action.
#include <cmath>
#include <sstream>

#include <gtest/gtest.h>

#include "protocol/json_reader.h"
#include "protocol/messages.h"
#include "server/config.h"
#include "server/default_scene.h"
#include "server/durable.h"
#include "server/session.h"
#include "server/token.h"
#include "tests/server/session_util.h"

namespace lensroom::server {
namespace {

using protocol::ErrorCode;
using test::lensPose;
using test::parse;
using test::threeUsers;

Session makeSession(AuthorityTable table = AuthorityTable::defaults(), SessionLimits limits = {}) {
  return Session(builtinScene(16, 32), threeUsers(), std::move(table), limits);
}

const Solid& lensSolid(const Session& s, const std::string& id) {
  return s.scene().findUser(id)->lens.solid;
}

// The radiologist in control of the surgeon's lens, locked to depth only.
void lockSurgeonDepthOnly(Session& s) {
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"take_control","target":"sur"})"), 10).ok());
  ASSERT_TRUE(
      s.apply("rad", parse(R"({"type":"lock","target":"sur","depth_only":true})"), 20).ok());
}

// Off-axis distance of `p` from the axis of `anchor`.
double offAxis(const Pose& anchor, const glm::dvec3& p) {
  const glm::dvec3 d = p - anchor.position;
  return glm::length(d - glm::dot(d, anchor.axis(2)) * anchor.axis(2));
}

TEST(AuthorityGate, PresetsCannotMoveALockedLensOffItsAxis) {
  for (const char* preset :
       {"focus-context", "focus-slice", "inner-exploration", "arbitrary-focus"}) {
    SCOPED_TRACE(preset);
    Session s = makeSession();
    lockSurgeonDepthOnly(s);
    const Solid before = lensSolid(s, "sur");
    // The surgeon turns its own camera (allowed), then asks for a preset that places the lens
    // from the camera: the lens may move along its axis only, and keeps its shape and size.
    ASSERT_TRUE(
        s.apply("sur",
                parse(R"({"type":"camera","eye":[300,120,-80],"target":[0,0,0],"up":[0,0,1]})"), 30)
            .ok());
    const auto r =
        s.apply("sur", parse(std::string(R"({"type":"set_preset","name":")") + preset + "\"}"), 40);
    ASSERT_TRUE(r.ok()) << r.error->message;
    const Solid after = lensSolid(s, "sur");
    EXPECT_EQ(after.pose.orientation, before.pose.orientation);
    EXPECT_LT(offAxis(before.pose, after.pose.position), 1e-9);
    EXPECT_EQ(after.size, before.size);
    EXPECT_EQ(after.shape, before.shape);
  }
}

TEST(AuthorityGate, CopyLensOntoALockedLensKeepsTheLocks) {
  Session s = makeSession();
  lockSurgeonDepthOnly(s);
  const Solid before = lensSolid(s, "sur");
  ASSERT_TRUE(
      s.apply(
           "rad",
           parse(
               R"({"type":"lens_pose","position":[20,-35,11],"orientation":[0.7071068,0.7071068,0,0]})"),
           30)
          .ok());
  ASSERT_TRUE(s.apply("rad", parse(R"({"type":"copy_lens","target":"sur"})"), 40).ok());
  const Solid after = lensSolid(s, "sur");
  EXPECT_EQ(after.pose.orientation, before.pose.orientation);
  EXPECT_LT(offAxis(before.pose, after.pose.position), 1e-9);
  EXPECT_EQ(after.size, before.size);
}

TEST(AuthorityGate, ThousandsOfTinyNudgesNeverCreepPastALock) {
  Session s = makeSession();
  lockSurgeonDepthOnly(s);
  const Pose anchor = lensPose(s, "sur");
  TimeUs t = 100;
  // Each nudge's locked components sit just under the tolerance (a client probing for "small").
  for (int i = 0; i < 5000; ++i) {
    const auto r = s.apply(
        "sur",
        parse(
            R"({"type":"lens_nudge","translate_mm":[9e-7,-9e-7,0.01],"rotate_rad":[9e-7,9e-7,9e-7]})"),
        t += 1000);
    ASSERT_TRUE(r.ok()) << r.error->message;
  }
  const Pose after = lensPose(s, "sur");
  EXPECT_EQ(after.orientation, anchor.orientation);  // bit for bit: nothing ever turned it
  EXPECT_LT(offAxis(anchor, after.position), 1e-9);  // one rounding, not 5000 of them
  EXPECT_NEAR(glm::dot(after.position - anchor.position, anchor.axis(2)), 50.0, 1e-6);

  // World-axis locks: a locked coordinate stays exactly where it was.
  Session w = makeSession();
  ASSERT_TRUE(w.apply("rad", parse(R"({"type":"take_control","target":"sur"})"), 1).ok());
  ASSERT_TRUE(
      w.apply(
           "rad",
           parse(
               R"({"type":"lock","target":"sur","translation":[true,false,true],"rotation":[true,true,true]})"),
           2)
          .ok());
  const Pose w0 = lensPose(w, "sur");
  // A move along world y, written in the lens frame: rotated back, its world x and z are rounding.
  const glm::dvec3 local = glm::inverse(w0.orientation) * glm::dvec3(0.0, 0.01, 0.0);
  const nlohmann::json nudge = {{"type", "lens_nudge"},
                                {"translate_mm", {local.x, local.y, local.z}},
                                {"rotate_rad", {5e-7, 0.0, 5e-7}}};
  t = 10;
  for (int i = 0; i < 2000; ++i) {
    const auto r = w.apply("sur", parse(nudge.dump()), t += 1000);
    ASSERT_TRUE(r.ok()) << r.error->message;
  }
  const Pose w1 = lensPose(w, "sur");
  EXPECT_EQ(w1.position.x, w0.position.x);
  EXPECT_EQ(w1.position.z, w0.position.z);
  EXPECT_EQ(w1.orientation, w0.orientation);
}

TEST(AuthorityGate, APresetIsAuthorisedForTheSculptPosesItAdds) {
  const auto deny = authorityRulesFromJson(JsonReader(nlohmann::json::parse(
      R"([{"actor":"surgeon","action":"sculpt","target":"session","effect":"deny","why":"the hospital keeps sculpting to radiologists"}])")));
  Session s = makeSession(AuthorityTable::withOverrides(deny));
  ASSERT_TRUE(s.scene().sculpt.saved.empty());
  auto r = s.apply("sur", parse(R"({"type":"set_preset","name":"arbitrary-focus"})"), 10);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::Denied);
  EXPECT_EQ(r.error->rule, "surgeon.sculpt.session");
  EXPECT_TRUE(s.scene().sculpt.saved.empty());
  EXPECT_EQ(s.scene().findUser("sur")->regions,
            makeSession().scene().findUser("sur")->regions);  // nothing changed
  // The radiologist, allowed to sculpt, gets the seeded poses.
  r = s.apply("rad", parse(R"({"type":"set_preset","name":"arbitrary-focus"})"), 20);
  ASSERT_TRUE(r.ok()) << r.error->message;
  EXPECT_FALSE(s.scene().sculpt.saved.empty());
}

TEST(AuthorityGate, TheBirdseyeViewIsAnActionOfItsOwn) {
  const auto deny = authorityRulesFromJson(JsonReader(nlohmann::json::parse(
      R"([{"actor":"surgeon","action":"set_birdseye","target":"session","effect":"deny","why":"the room screen is the radiologist's"}])")));
  Session s = makeSession(AuthorityTable::withOverrides(deny));
  auto r = s.apply("sur",
                   parse(R"({"type":"viewport","view":"birdseye","width":640,"height":480})"), 10);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->rule, "surgeon.set_birdseye.session");
  EXPECT_EQ(r.error->field, "/view");
  r = s.apply(
      "sur",
      parse(
          R"({"type":"camera","view":"birdseye","eye":[0,-300,0],"target":[0,0,0],"up":[0,0,1]})"),
      10);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->rule, "surgeon.set_birdseye.session");
  // Its own view stays the surgeon's.
  EXPECT_TRUE(s.apply("sur", parse(R"({"type":"viewport","width":640,"height":480})"), 20).ok());
  EXPECT_TRUE(
      s.apply("rad", parse(R"({"type":"viewport","view":"birdseye","width":640,"height":480})"), 30)
          .ok());
  // A config that still names set_view on the session is told what to write instead.
  EXPECT_THROW(
      authorityRulesFromJson(JsonReader(nlohmann::json::parse(
          R"([{"actor":"surgeon","action":"set_view","target":"session","effect":"deny"}])"))),
      JsonPathError);
}

TEST(AuthorityGate, PerUserCostsAreCapped) {
  SessionLimits limits;
  limits.maxTracePoses = 50;
  limits.maxSculptUndo = 8;
  limits.maxViewportPixels = 1024 * 768;
  Session s = makeSession(AuthorityTable::defaults(), limits);
  // A viewport over the pixel cap is refused, the bird's-eye one too; at the cap it is accepted.
  auto r = s.apply("rad",
                   parse(R"({"type":"viewport","view":"birdseye","width":4096,"height":4096})"), 1);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error->code, ErrorCode::BadField);
  EXPECT_NE(r.error->message.find("max_viewport_pixels"), std::string::npos) << r.error->message;
  EXPECT_TRUE(s.apply("rad", parse(R"({"type":"viewport","width":1024,"height":768})"), 2).ok());
  EXPECT_FALSE(s.apply("rad", parse(R"({"type":"viewport","width":1025,"height":768})"), 3).ok());

  // An hour of trace at 10 poses/s keeps the whole hour in at most 50 poses.
  ASSERT_TRUE(
      s.apply("rad", parse(R"({"type":"trace","span_s":3600,"enabled":true,"paused":false})"), 4)
          .ok());
  TimeUs t = 10;
  for (int i = 0; i < 4000; ++i) {
    const double x = 0.01 * (i % 100);
    ASSERT_TRUE(s.apply("rad",
                        parse(R"({"type":"lens_pose","position":[)" + std::to_string(x) +
                              R"(,0,0],"orientation":[1,0,0,0]})"),
                        t += 1'000'000)
                    .ok());
  }
  const LensHistory& h = s.scene().findUser("rad")->lensHistory;
  ASSERT_FALSE(h.entries.empty());
  EXPECT_LE(h.entries.size(), 50u);
  EXPECT_LE(h.traceCount(t), 50u);
  EXPECT_GE(h.entries.back().t - h.entries.front().t,
            3000 * kMicrosPerSecond);  // still about an hour long

  // Undo keeps the newest steps only.
  for (int i = 0; i < 30; ++i)
    ASSERT_TRUE(s.apply("rad", parse(R"({"type":"sculpt","action":"save"})"), t += 1000).ok());
  EXPECT_EQ(s.undoDepth(), 8u);
  int undone = 0;
  while (s.apply("rad", parse(R"({"type":"sculpt","action":"undo"})"), t += 1000).ok()) ++undone;
  EXPECT_EQ(undone, 8);
  EXPECT_EQ(s.scene().sculpt.saved.size(), 22u);
}

TEST(AuthorityGate, ControlEndsAfterTheGraceWithoutAConnection) {
  SessionLimits limits;
  limits.controlGraceUs = 30 * kMicrosPerSecond;
  Session s = makeSession(AuthorityTable::defaults(), limits);
  s.resetPresence(0);
  s.setConnected("rad", true, 0);
  lockSurgeonDepthOnly(s);
  EXPECT_TRUE(s.expiredControls(100 * kMicrosPerSecond).empty());  // connected: no expiry
  s.setConnected("rad", false, 10 * kMicrosPerSecond);
  EXPECT_TRUE(s.expiredControls(39 * kMicrosPerSecond).empty());
  // A reconnect within the grace keeps the control.
  s.setConnected("rad", true, 20 * kMicrosPerSecond);
  s.setConnected("rad", false, 25 * kMicrosPerSecond);
  EXPECT_TRUE(s.expiredControls(54 * kMicrosPerSecond).empty());
  const auto expired = s.expiredControls(55 * kMicrosPerSecond);
  ASSERT_EQ(expired.size(), 1u);
  EXPECT_EQ(expired[0], (std::pair<std::string, std::string>{"sur", "rad"}));
  // The server ends it with the holder's own release, which the holder may always send.
  ASSERT_TRUE(
      s.apply("rad", parse(R"({"type":"release_control","target":"sur"})"), 55 * kMicrosPerSecond)
          .ok());
  EXPECT_FALSE(s.controllerOf("sur"));
  EXPECT_FALSE(s.depthOnly("sur"));
  EXPECT_FALSE(s.scene().findUser("sur")->lens.locks.any());
  // A restarted server counts the holder absent from its start.
  Session r = makeSession(AuthorityTable::defaults(), limits);
  lockSurgeonDepthOnly(r);
  r.resetPresence(1000 * kMicrosPerSecond);
  EXPECT_TRUE(r.expiredControls(1029 * kMicrosPerSecond).empty());
  EXPECT_EQ(r.expiredControls(1030 * kMicrosPerSecond).size(), 1u);
}

TEST(AuthorityGate, AJournalHeaderCarriesTheLimitsSoThatAReplayKeepsThem) {
  ServerConfig c;
  c.sessionLimits.maxSculptUndo = 3;
  c.sessionLimits.maxTracePoses = 17;
  JournalRecord r;
  r.kind = RecordKind::Header;
  r.json = journalHeaderJson(builtinScene(16, 32), ".", threeUsers(), c).dump();
  const JournalHeader h = parseJournalHeader(r);
  EXPECT_EQ(h.limits, c.sessionLimits);
  EXPECT_EQ(sessionFromHeader(h).limits(), c.sessionLimits);
  // Default limits write nothing (journals of the defaults read as before).
  r.json = journalHeaderJson(builtinScene(16, 32), ".", threeUsers(), ServerConfig{}).dump();
  EXPECT_FALSE(nlohmann::json::parse(r.json).contains("limits"));
}

TEST(AuthorityGate, UserIdsFollowOnePattern) {
  for (const char* bad : {"../x", "Rad", "a b", "", "x/y", "abcdefghijabcdefghijabcdefghijabc"}) {
    SCOPED_TRACE(bad);
    EXPECT_FALSE(protocol::isValidUserId(bad));
    auto users = threeUsers();
    users[0].id = bad;
    EXPECT_THROW(Session(builtinScene(16, 32), users), std::invalid_argument);
    const auto doc = nlohmann::json::parse(R"({"users":[{"id":"x","role":"surgeon"}]})");
    auto bent = doc;
    bent["users"][0]["id"] = bad;
    EXPECT_THROW(configFromJson(bent), ConfigError);
  }
  EXPECT_TRUE(protocol::isValidUserId("dr_rad-2"));
}

TEST(AuthorityGate, TokensAreKeptAsDigestsAndMayBeConfiguredAsOne) {
  const std::string token = "correct-horse-battery-staple";
  const std::string hex = toHex(tokenDigest(token));
  // The digest of "abc" (FIPS 180-2's example): the hex a config holds is sha256sum's.
  EXPECT_EQ(toHex(tokenDigest("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  auto doc = nlohmann::json::parse(
      R"({"users":[{"id":"sur","role":"surgeon"},{"id":"rad","role":"radiologist","token":"tok-rad-0123456789"}]})");
  doc["users"][0]["token_sha256"] = hex;
  ServerConfig c = configFromJson(doc);
  std::ostringstream log;
  completeUsers(c, log);
  EXPECT_EQ(log.str(), "");  // nothing generated, nothing printed
  Session s(builtinScene(16, 32), sessionUsers(c));
  ASSERT_NE(s.userByToken(token), nullptr);
  EXPECT_EQ(s.userByToken(token)->id, "sur");
  EXPECT_EQ(s.userByToken("tok-rad-0123456789")->id, "rad");
  EXPECT_EQ(s.userByToken(hex), nullptr);                        // the digest is not a token
  for (const auto& u : s.users()) EXPECT_TRUE(u.token.empty());  // no plain token is kept
  doc["users"][0]["token_sha256"] = "not-hex";
  EXPECT_THROW(configFromJson(doc), ConfigError);
  // Generated tokens: 128 bits from RAND_bytes, never twice the same.
  EXPECT_EQ(generateToken().size(), 32u);
  EXPECT_NE(generateToken(), generateToken());
}

TEST(AuthorityGate, ErrorsQuoteOnlyAShortPrefixOfWhatTheyWereSent) {
  const std::string huge(60000, 'q');
  const auto parsed = protocol::parseClientMessage(R"({"type":"lens_nudge",")" + huge + R"(":1})");
  ASSERT_FALSE(parsed.message);
  const std::string text = protocol::errorMessage(parsed.error, std::nullopt).dump();
  EXPECT_LT(text.size(), 600u) << text.substr(0, 200);
  Session s = makeSession();
  const auto r = s.apply("rad",
                         parse(R"({"type":"set_assignment","region":"focus","dataset":")" +
                               std::string(250, 'd') + "\"}"),
                         1);
  ASSERT_FALSE(r.ok());
  EXPECT_LT(r.error->message.size(), 120u) << r.error->message;
}

}  // namespace
}  // namespace lensroom::server
