// The authority table (pure): who may do what to whom, the rule each answer names, and rules a
// config adds or overrides, validated and applied through a Session.
#include <gtest/gtest.h>

#include "protocol/json_reader.h"
#include "protocol/messages.h"
#include "server/authority.h"
#include "server/config.h"
#include "server/default_scene.h"
#include "server/session.h"

namespace lensroom::server {
namespace {

const AuthorityTable kTable = AuthorityTable::defaults();

TEST(Authority, RadiologistOverSurgeonWhileInControl) {
  EXPECT_EQ(kTable.lookup("radiologist", Action::TakeControl, "surgeon").effect, Effect::Allow);
  const Rule move = kTable.lookup("radiologist", Action::MoveLens, "surgeon");
  EXPECT_EQ(move.effect, Effect::Constrained);
  EXPECT_TRUE(move.constraints & kRequiresControl);
  EXPECT_TRUE(move.constraints & kWithinLocks);
  EXPECT_EQ(move.name(), "radiologist.move_lens.surgeon");
  for (Action a : {Action::LockDof, Action::CopyLens, Action::SetRegions}) {
    const Rule r = kTable.lookup("radiologist", a, "surgeon");
    EXPECT_EQ(r.effect, Effect::Constrained) << actionName(a);
    EXPECT_TRUE(r.constraints & kRequiresControl) << actionName(a);
  }
}

TEST(Authority, NobodyOverTheRadiologist) {
  for (const char* role : {"radiologist", "surgeon", "observer"}) {
    for (Action a : {Action::MoveLens, Action::TakeControl, Action::LockDof, Action::CopyLens,
                     Action::SetRegions, Action::SetView}) {
      const Rule r = kTable.lookup(role, a, "radiologist");
      EXPECT_EQ(r.effect, Effect::Deny) << r.name();
      EXPECT_FALSE(r.why.empty()) << r.name();
    }
  }
}

TEST(Authority, SurgeonMovesOwnLensWithinLocksButCannotLiftThem) {
  const Rule move = kTable.lookup("surgeon", Action::MoveLens, "self");
  EXPECT_EQ(move.effect, Effect::Constrained);
  EXPECT_EQ(move.constraints, static_cast<unsigned>(kWithinLocks));
  EXPECT_EQ(kTable.lookup("surgeon", Action::LockDof, "self").effect, Effect::Deny);
  EXPECT_EQ(kTable.lookup("surgeon", Action::TakeControl, "surgeon").effect, Effect::Deny);
}

TEST(Authority, ObserversOnlyWatch) {
  for (const char* target : {"radiologist", "surgeon", "session"}) {
    EXPECT_EQ(kTable.lookup("observer", Action::WatchView, target).effect, Effect::Allow) << target;
  }
  for (Action a : {Action::MoveLens, Action::SetRegions, Action::SetView, Action::LockDof,
                   Action::CopyLens, Action::TakeControl, Action::ReleaseControl, Action::Sculpt}) {
    for (const char* target : {"self", "radiologist", "surgeon", "session"}) {
      const Rule r = kTable.lookup("observer", a, target);
      EXPECT_EQ(r.effect, Effect::Deny) << r.name();
      EXPECT_EQ(r.why, "observers only watch") << r.name();
    }
  }
}

TEST(Authority, UnlistedTriplesAreDeniedByANamedRule) {
  const Rule r = kTable.lookup("janitor", Action::Sculpt, "session");
  EXPECT_EQ(r.effect, Effect::Deny);
  EXPECT_EQ(r.name(), "janitor.sculpt.session");
  EXPECT_EQ(r.why, "not in the authority table");
}

TEST(Authority, EveryListedTripleIsUnique) {
  const auto& rules = kTable.rules();
  for (std::size_t i = 0; i < rules.size(); ++i) {
    for (std::size_t j = i + 1; j < rules.size(); ++j) {
      EXPECT_NE(rules[i].name(), rules[j].name()) << "a triple listed twice: the first would win";
    }
  }
}

// ---- configured rules (a config's "authority" array) --------------------------------------

std::vector<Rule> rulesFrom(const char* text) {
  return authorityRulesFromJson(JsonReader(nlohmann::json::parse(text), "/authority"));
}

std::string ruleError(const char* text) {
  try {
    rulesFrom(text);
  } catch (const JsonPathError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(AuthorityConfig, MistakesNameTheEntry) {
  auto startsWith = [](const std::string& s, const char* p) { return s.rfind(p, 0) == 0; };
  const std::pair<const char*, const char*> cases[] = {
      {R"([{"actor":"janitor","action":"sculpt","target":"session","effect":"allow"}])",
       "/authority/0/actor:"},
      {R"([{"actor":"surgeon","action":"fly","target":"self","effect":"allow"}])",
       "/authority/0/action:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"nurse","effect":"allow"}])",
       "/authority/0/target:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"observer","effect":"allow"}])",
       "/authority/0/target:"},
      {R"([{"actor":"surgeon","action":"sculpt","target":"surgeon","effect":"allow"}])",
       "/authority/0/target:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"session","effect":"allow"}])",
       "/authority/0/target:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"maybe"}])",
       "/authority/0/effect:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"allow","constraints":["within_locks"]}])",
       "/authority/0/constraints:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"constrained"}])",
       "/authority/0:"},
      {R"([{"actor":"surgeon","action":"take_control","target":"radiologist","effect":"constrained","constraints":["within_locks"]}])",
       "/authority/0/constraints/0:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"constrained","constraints":["requires_control"]}])",
       "/authority/0/constraints/0:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"allow","colour":"red"}])",
       "/authority/0/colour:"},
      {R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"allow"},
           {"actor":"surgeon","action":"move_lens","target":"self","effect":"deny"}])",
       "/authority/1:"},
  };
  for (const auto& [text, pointer] : cases) {
    const std::string e = ruleError(text);
    EXPECT_TRUE(startsWith(e, pointer)) << text << "\n  gave: " << e;
  }
  // The duplicate names the first entry too.
  EXPECT_NE(ruleError(R"([{"actor":"surgeon","action":"move_lens","target":"self","effect":"allow"},
                          {"actor":"surgeon","action":"move_lens","target":"self","effect":"deny"}])")
                .find("/authority/0"),
            std::string::npos);
  // Through a whole config document.
  try {
    configFromJson(nlohmann::json::parse(R"({"authority":[{"actor":"surgeon"}]})"));
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "/authority/0: missing member \"action\"");
  }
}

TEST(AuthorityConfig, OverridesReplaceInPlaceAndExtensionsAreAdded) {
  const auto rules = rulesFrom(R"([
    {"actor":"radiologist","action":"take_control","target":"surgeon","effect":"deny","why":"the surgeon keeps the lens"},
    {"actor":"surgeon","action":"take_control","target":"radiologist","effect":"allow"},
    {"actor":"surgeon","action":"move_lens","target":"radiologist","effect":"constrained","constraints":["requires_control","within_locks"]}])");
  const AuthorityTable t = AuthorityTable::withOverrides(rules);
  const Rule take = t.lookup("radiologist", Action::TakeControl, "surgeon");
  EXPECT_EQ(take.effect, Effect::Deny);
  EXPECT_EQ(take.why, "the surgeon keeps the lens");
  EXPECT_EQ(t.lookup("surgeon", Action::TakeControl, "radiologist").effect, Effect::Allow);
  const Rule move = t.lookup("surgeon", Action::MoveLens, "radiologist");
  EXPECT_EQ(move.effect, Effect::Constrained);
  EXPECT_EQ(move.constraints, static_cast<unsigned>(kRequiresControl | kWithinLocks));
  EXPECT_EQ(t.rules().size(),
            AuthorityTable::defaults().rules().size());  // all three replaced defaults
  // The JSON form reads back to the same rules (the journal header keeps them).
  const auto back = authorityRulesFromJson(JsonReader(authorityRulesToJson(rules), "/authority"));
  EXPECT_EQ(authorityRulesToJson(back), authorityRulesToJson(rules));
}

protocol::Body parse(const std::string& text) {
  const auto r = protocol::parseClientMessage(text);
  if (!r.message) throw std::runtime_error("test message does not parse: " + r.error.message);
  return r.message->body;
}

TEST(AuthorityConfig, ConfiguredRulesChangeWhatTheSessionAllows) {
  const std::vector<SessionUser> users = {
      {"rad", "Radiologist", "radiologist", "tok-rad-0123456789"},
      {"sur", "Surgeon", "surgeon", "tok-sur-0123456789"},
      {"obs", "Observer", "observer", "tok-obs-0123456789"}};
  Session plain(builtinScene(16, 32), users);
  Session configured(builtinScene(16, 32), users, AuthorityTable::withOverrides(rulesFrom(R"([
    {"actor":"radiologist","action":"take_control","target":"surgeon","effect":"deny","why":"the surgeon keeps the lens"},
    {"actor":"surgeon","action":"take_control","target":"radiologist","effect":"allow"},
    {"actor":"surgeon","action":"move_lens","target":"radiologist","effect":"constrained","constraints":["requires_control"]},
    {"actor":"observer","action":"sculpt","target":"session","effect":"allow"}])")));
  const auto take = parse(R"({"type":"take_control","target":"sur"})");
  EXPECT_TRUE(plain.apply("rad", take, 1).ok());
  const ApplyResult refused = configured.apply("rad", take, 1);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error->code, protocol::ErrorCode::Denied);
  EXPECT_EQ(refused.error->rule, "radiologist.take_control.surgeon");
  EXPECT_NE(refused.error->message.find("the surgeon keeps the lens"), std::string::npos);
  EXPECT_FALSE(configured.controllerOf("sur"));

  // The surgeon over the radiologist: refused by default, constrained by the config.
  const auto nudge = parse(R"({"type":"lens_nudge","target":"rad","translate_mm":[1,0,0]})");
  EXPECT_EQ(plain.apply("sur", nudge, 2).error->code, protocol::ErrorCode::Denied);
  EXPECT_EQ(configured.apply("sur", nudge, 2).error->code, protocol::ErrorCode::NotInControl);
  ASSERT_TRUE(configured.apply("sur", parse(R"({"type":"take_control","target":"rad"})"), 3).ok());
  const glm::dvec3 before = configured.scene().findUser("rad")->lens.solid.pose.position;
  ASSERT_TRUE(configured.apply("sur", nudge, 4).ok());
  EXPECT_NE(configured.scene().findUser("rad")->lens.solid.pose.position, before);

  // An observer allowed to sculpt may undo the radiologist's save.
  const auto save = parse(R"({"type":"sculpt","action":"save"})");
  const auto undo = parse(R"({"type":"sculpt","action":"undo"})");
  ASSERT_TRUE(configured.apply("rad", save, 5).ok());
  EXPECT_TRUE(configured.apply("obs", undo, 6).ok());
  ASSERT_TRUE(plain.apply("rad", save, 5).ok());
  EXPECT_EQ(plain.apply("obs", undo, 6).error->code, protocol::ErrorCode::Denied);
}

}  // namespace
}  // namespace lensroom::server
