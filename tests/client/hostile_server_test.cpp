// A broken or hostile server cannot crash the client: every text message is checked before the
// client keeps any of it (JSON nested at most 64 levels, refused while parsing; each member the
// client reads has the type it reads it as). A bad message is logged, shown as the last error and
// counted; the connection stays, and the next good message is used. The fake server in
// fake_ws_server.h sends each script after the client's hello; the client runs headless, so its
// own readers (input context, HUD) see whatever was kept.
#include <chrono>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/app.h"
#include "tests/client/fake_ws_server.h"

namespace lensroom::test {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kWaitClient =
    20s;  // generous (a loaded 2-core machine); never asserted as a duration

json goodWelcome(const std::string& name = "Radiologist") {
  return {{"type", "welcome"},
          {"protocol", 1},
          {"you", {{"id", "rad"}, {"name", name}, {"role", "radiologist"}, {"view", 1}}},
          {"views", {{{"id", 0}, {"name", "birdseye"}}, {{"id", 1}, {"name", "rad"}}}},
          {"presets", {"volume-context"}},
          {"state", {{"type", "state"}, {"users", json::array()}}}};
}

json goodState(const std::string& name) {
  return {{"type", "state"},
          {"users",
           {{{"id", "rad"},
             {"name", name},
             {"role", "radiologist"},
             {"connected", true},
             {"view", 1},
             {"lens", {{"position", {1, 2, 3}}, {"orientation", {1, 0, 0, 0}}}},
             {"controller", nullptr}}}}};
}

// `message` with one more member, `key`, of `depth` nested arrays, as text (a json value that
// deep cannot be copied or dumped: both recurse once per level).
std::string withDeep(const json& message, const char* key, int depth) {
  std::string s = message.dump();
  s.pop_back();  // the closing brace
  return s + ",\"" + key + "\":" + std::string(static_cast<std::size_t>(depth), '[') +
         std::string(static_cast<std::size_t>(depth), ']') + "}";
}

// Runs a headless client against `script` until it has ignored `bad` messages and the state's
// first user is named `lastName` (the good message at the end of the script), calling the
// readers the window would call every step.
struct Outcome {
  std::uint64_t badMessages = 0;
  std::string lastError, hudError, selfId, stateName, log;
  std::optional<std::uint32_t> selfView;
  client::Link link = client::Link::Waiting;
  int hellos = 0;
};
Outcome runAgainst(const std::vector<FakeMessage>& script, std::uint64_t bad,
                   const std::string& lastName) {
  FakeServer srv(script);
  EXPECT_GT(srv.port(), 0) << "the test's lws server did not listen";
  client::ClientOptions o;
  o.url = "ws://127.0.0.1:" + std::to_string(srv.port());
  o.token = "token-radiologist-0001";
  testing::internal::CaptureStderr();
  Outcome r;
  {
    client::ClientApp app(o, nullptr);
    auto done = [&] {
      const json& st = app.session().state();
      return app.session().badMessages() >= bad && st.contains("users") && st["users"].is_array() &&
             !st["users"].empty() && st["users"][0].value("name", "") == lastName;
    };
    const auto end = std::chrono::steady_clock::now() + kWaitClient;
    while (std::chrono::steady_clock::now() < end && !done()) {
      app.step();
      (void)app.context();
      r.hudError = app.hudInfo().error;
      std::this_thread::sleep_for(2ms);
    }
    r.badMessages = app.session().badMessages();
    r.lastError = app.session().lastError();
    r.selfId = app.session().selfId();
    r.selfView = app.session().viewId("self");
    r.link = app.session().link();
    const json& st = app.session().state();
    if (st.contains("users") && st["users"].is_array() && !st["users"].empty())
      r.stateName = st["users"][0].value("name", "");
  }
  r.log = testing::internal::GetCapturedStderr();
  r.hellos = srv.hellos();
  return r;
}

TEST(ClientHostileServer, DeeplyNestedJsonIsRefusedWhileParsingAndTheNextGoodMessageIsUsed) {
  // Each is otherwise valid: the client used to keep (copy) a welcome and log an error's seq.
  const json error = {{"type", "error"}, {"code", "denied"}, {"message", "no"}};
  const Outcome r = runAgainst(
      {textMessage(withDeep(goodWelcome(), "authority", 100000)), textMessage(goodWelcome().dump()),
       textMessage(withDeep(goodState("deep"), "sculpt", 100000)),
       textMessage(withDeep(error, "seq", 100000)), textMessage(goodState("after").dump())},
      3, "after");
  EXPECT_EQ(r.badMessages, 3u);
  EXPECT_EQ(r.link, client::Link::Connected);
  EXPECT_EQ(r.selfId, "rad");
  EXPECT_EQ(r.stateName, "after") << "the good state after the deep one";
  EXPECT_EQ(r.hellos, 1) << "a bad message is not a broken connection";
  EXPECT_NE(r.lastError.find("nested deeper than 64"), std::string::npos) << r.lastError;
  EXPECT_NE(r.log.find("nested deeper than 64"), std::string::npos) << "logged";
}

TEST(ClientHostileServer, MembersOfTheWrongTypeAreRefusedAndTheClientCarriesOn) {
  json noView = goodWelcome();
  noView["you"].erase("view");
  json viewsNotArray = goodWelcome();
  viewsNotArray["views"] = {{"id", 0}};
  json youNotObject = goodWelcome();
  youNotObject["you"] = "rad";
  json idNotString = goodWelcome();
  idNotString["you"]["id"] = 7;
  json usersNotArray = goodState("x");
  usersNotArray["users"] = {{"id", "rad"}};
  json userNotObject = goodState("x");
  userNotObject["users"] = {"rad"};
  json userIdNumber = goodState("x");
  userIdNumber["users"][0]["id"] = 3;
  json lensNotObject = goodState("x");
  lensNotObject["users"][0]["lens"] = json::array({1, 2, 3});
  json viewNegative = goodState("x");
  viewNegative["users"][0]["view"] = -1;
  json errorCodeNumber = {{"type", "error"}, {"code", 5}, {"message", "?"}};
  const std::vector<FakeMessage> script = {
      textMessage(noView.dump()),
      textMessage(viewsNotArray.dump()),
      textMessage(youNotObject.dump()),
      textMessage(idNotString.dump()),
      textMessage(goodWelcome().dump()),
      textMessage(usersNotArray.dump()),
      textMessage(userNotObject.dump()),
      textMessage(userIdNumber.dump()),
      textMessage(lensNotObject.dump()),
      textMessage(viewNegative.dump()),
      textMessage(errorCodeNumber.dump()),
      textMessage("[1,2,3]"),
      textMessage("{\"type\":7}"),
      textMessage("not json"),
      textMessage(goodState("after").dump()),
  };
  const Outcome r = runAgainst(script, 13, "after");
  EXPECT_EQ(r.badMessages, 13u) << r.log;
  EXPECT_EQ(r.link, client::Link::Connected);
  EXPECT_EQ(r.selfId, "rad");
  ASSERT_TRUE(r.selfView);
  EXPECT_EQ(*r.selfView, 1u);
  EXPECT_EQ(r.stateName, "after");
  EXPECT_EQ(r.hellos, 1);
  EXPECT_NE(r.log.find("welcome /you: missing member \"view\""), std::string::npos) << r.log;
  EXPECT_NE(r.log.find("/users: expected an array"), std::string::npos) << r.log;
  EXPECT_NE(r.log.find("/users/0/id: expected a string"), std::string::npos) << r.log;
  EXPECT_NE(r.lastError.find("bad server message"), std::string::npos) << r.lastError;
  EXPECT_NE(r.hudError.find("bad server message"), std::string::npos)
      << "the HUD shows it: " << r.hudError;
}

}  // namespace
}  // namespace lensroom::test
