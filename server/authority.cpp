#include "server/authority.h"

#include <map>

#include "protocol/json_reader.h"
#include "protocol/messages.h"

namespace lensroom::server {

const char* actionName(Action a) {
  switch (a) {
    case Action::MoveLens:
      return "move_lens";
    case Action::SetRegions:
      return "set_regions";
    case Action::SetView:
      return "set_view";
    case Action::SetBirdseye:
      return "set_birdseye";
    case Action::WatchView:
      return "watch_view";
    case Action::LockDof:
      return "lock_dof";
    case Action::CopyLens:
      return "copy_lens";
    case Action::TakeControl:
      return "take_control";
    case Action::ReleaseControl:
      return "release_control";
    case Action::Sculpt:
      return "sculpt";
    case Action::StoreView:
      return "store_view";
  }
  return "unknown";
}

std::optional<Action> actionFromName(const std::string& name) {
  for (Action a : {Action::MoveLens, Action::SetRegions, Action::SetView, Action::SetBirdseye,
                   Action::WatchView, Action::LockDof, Action::CopyLens, Action::TakeControl,
                   Action::ReleaseControl, Action::Sculpt, Action::StoreView}) {
    if (name == actionName(a)) return a;
  }
  return std::nullopt;
}

const char* effectName(Effect e) {
  switch (e) {
    case Effect::Allow:
      return "allow";
    case Effect::Deny:
      return "deny";
    case Effect::Constrained:
      return "constrained";
  }
  return "deny";
}

std::string Rule::name() const {
  return actorRole + "." + actionName(action) + "." + target;
}

AuthorityTable AuthorityTable::defaults() {
  using A = Action;
  const Effect Y = Effect::Allow, N = Effect::Deny, C = Effect::Constrained;
  const unsigned ctl = kRequiresControl, lk = kWithinLocks;
  std::vector<Rule> r = {
      // Radiologist: own lens and view; over a surgeon's lens once in control; the shared state.
      {"radiologist", A::MoveLens, "self", C, lk, "moves within the lens's locks"},
      {"radiologist", A::SetRegions, "self", Y, 0, "own regions"},
      {"radiologist", A::SetView, "self", Y, 0, "own view"},
      {"radiologist", A::WatchView, "self", Y, 0, "own view"},
      {"radiologist", A::LockDof, "self", Y, 0, "own lens"},
      {"radiologist", A::TakeControl, "surgeon", Y, 0, "radiologist over surgeon"},
      {"radiologist", A::ReleaseControl, "surgeon", C, ctl, "releases what it holds"},
      {"radiologist", A::MoveLens, "surgeon", C, ctl | lk,
       "radiologist over surgeon, while in control and within the locks"},
      {"radiologist", A::SetRegions, "surgeon", C, ctl,
       "radiologist over surgeon, while in control"},
      {"radiologist", A::LockDof, "surgeon", C, ctl, "radiologist over surgeon, while in control"},
      {"radiologist", A::CopyLens, "surgeon", C, ctl, "radiologist over surgeon, while in control"},
      {"radiologist", A::SetView, "surgeon", N, 0, "a surgeon's camera is the surgeon's own"},
      {"radiologist", A::WatchView, "surgeon", Y, 0, "views may be watched"},
      {"radiologist", A::WatchView, "radiologist", Y, 0, "views may be watched"},
      {"radiologist", A::MoveLens, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"radiologist", A::TakeControl, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"radiologist", A::Sculpt, "session", Y, 0, "shared sculpt region"},
      {"radiologist", A::StoreView, "session", Y, 0, "views go into the patient's study"},
      {"radiologist", A::SetBirdseye, "session", Y, 0, "bird's-eye camera and viewport"},
      {"radiologist", A::WatchView, "session", Y, 0, "bird's-eye view"},
      // Surgeon: own lens within the locks its controller set; watches others; never acts on them.
      {"surgeon", A::MoveLens, "self", C, lk, "moves within the locks set by its controller"},
      {"surgeon", A::SetRegions, "self", Y, 0, "own regions"},
      {"surgeon", A::SetView, "self", Y, 0, "own view"},
      {"surgeon", A::WatchView, "self", Y, 0, "own view"},
      {"surgeon", A::LockDof, "self", N, 0,
       "a surgeon's locks are set by the radiologist in control"},
      {"surgeon", A::MoveLens, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::TakeControl, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::LockDof, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::CopyLens, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::SetRegions, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::WatchView, "radiologist", Y, 0, "views may be watched"},
      {"surgeon", A::WatchView, "surgeon", Y, 0, "views may be watched"},
      {"surgeon", A::Sculpt, "session", Y, 0, "shared sculpt region"},
      {"surgeon", A::StoreView, "session", Y, 0, "views go into the patient's study"},
      {"surgeon", A::SetBirdseye, "session", Y, 0, "bird's-eye camera and viewport"},
      {"surgeon", A::WatchView, "session", Y, 0, "bird's-eye view"},
      // Observer: watches every view, changes nothing.
      {"observer", A::WatchView, "radiologist", Y, 0, "observers watch"},
      {"observer", A::WatchView, "surgeon", Y, 0, "observers watch"},
      {"observer", A::WatchView, "session", Y, 0, "observers watch"},
      {"observer", A::Sculpt, "session", N, 0, "observers only watch"},
      {"observer", A::StoreView, "session", N, 0, "observers only watch"},
      {"observer", A::SetBirdseye, "session", N, 0, "observers only watch"},
  };
  return AuthorityTable(std::move(r));
}

Rule AuthorityTable::lookup(const std::string& actorRole, Action action,
                            const std::string& target) const {
  for (const Rule& rule : rules_) {
    if (rule.actorRole == actorRole && rule.action == action && rule.target == target) return rule;
  }
  Rule deny;
  deny.actorRole = actorRole;
  deny.action = action;
  deny.target = target;
  deny.effect = Effect::Deny;
  deny.why = actorRole == "observer" ? "observers only watch" : "not in the authority table";
  return deny;
}

AuthorityTable AuthorityTable::withOverrides(const std::vector<Rule>& overrides) {
  std::vector<Rule> rules = defaults().rules();
  for (const Rule& o : overrides) {
    bool replaced = false;
    for (Rule& r : rules) {
      if (r.name() == o.name()) {
        r = o;
        replaced = true;
      }
    }
    if (!replaced) rules.push_back(o);
  }
  return AuthorityTable(std::move(rules));
}

std::vector<Rule> authorityRulesFromJson(const JsonReader& array) {
  std::vector<Rule> out;
  std::map<std::string, std::string> seen;  // rule name -> the entry's pointer
  const std::vector<std::string> roles = {"radiologist", "surgeon", "observer"};
  for (const JsonReader& e : array.array(0, 1000)) {
    e.requireObject();
    e.allowOnly({"actor", "action", "target", "effect", "constraints", "why"});
    Rule r;
    r.actorRole = e.at("actor").oneOf(roles, "role");
    const std::string action = e.at("action").string();
    const auto a = actionFromName(action);
    if (!a) {
      e.at("action").fail(
          "unknown action " + protocol::quoteClient(action) +
          " (move_lens, set_regions, set_view, set_birdseye, watch_view, lock_dof, copy_lens, "
          "take_control, release_control, sculpt, store_view)");
    }
    r.action = *a;
    r.target = e.at("target").oneOf(
        {kTargetSelf, kTargetSession, "radiologist", "surgeon", "observer"}, "target");
    // A rule for a triple no input can ask about would never apply: refuse it rather than let an
    // operator believe it does.
    if (r.target == "observer") e.at("target").fail("observers have no lens and no view to act on");
    const bool sessionAction = r.action == Action::Sculpt || r.action == Action::SetBirdseye ||
                               r.action == Action::StoreView;
    const bool either = r.action == Action::WatchView;
    if (sessionAction && r.target != kTargetSession) {
      e.at("target").fail(std::string(actionName(r.action)) + " acts on the session only");
    }
    if (r.action == Action::SetView && r.target == kTargetSession) {
      e.at("target").fail("the bird's-eye camera and viewport are set_birdseye");
    }
    if (!sessionAction && !either && r.target == kTargetSession) {
      e.at("target").fail(std::string(actionName(r.action)) +
                          " acts on a lens: self or a role, not the session");
    }
    r.effect = [&] {
      const std::string v = e.at("effect").oneOf({"allow", "deny", "constrained"}, "effect");
      return v == "allow" ? Effect::Allow : v == "deny" ? Effect::Deny : Effect::Constrained;
    }();
    if (auto cs = e.find("constraints")) {
      if (r.effect != Effect::Constrained)
        cs->fail("constraints go with effect \"constrained\" only");
      for (const JsonReader& c : cs->array(1, 2)) {
        const std::string v = c.oneOf({"requires_control", "within_locks"}, "constraint");
        const unsigned bit = v == "requires_control" ? kRequiresControl : kWithinLocks;
        if ((r.constraints & bit) != 0) c.fail("\"" + v + "\" listed twice");
        if (bit == kWithinLocks && r.action != Action::MoveLens)
          c.fail("within_locks applies to move_lens only");
        if (bit == kRequiresControl && (r.target == kTargetSelf || r.target == kTargetSession)) {
          c.fail("requires_control needs another user's lens as target, not " + r.target);
        }
        r.constraints |= bit;
      }
    } else if (r.effect == Effect::Constrained) {
      e.fail("effect \"constrained\" needs \"constraints\": requires_control and/or within_locks");
    }
    r.why = e.find("why") ? e.at("why").string() : std::string("set in the server's config");
    if (r.why.empty() || r.why.size() > 200) e.at("why").fail("1 to 200 characters");
    const auto [it, fresh] = seen.emplace(r.name(), e.pointer());
    if (!fresh) e.fail("the rule " + r.name() + " is already given at " + it->second);
    out.push_back(std::move(r));
  }
  return out;
}

nlohmann::json authorityRulesToJson(const std::vector<Rule>& rules) {
  nlohmann::json out = nlohmann::json::array();
  for (const Rule& r : rules) {
    nlohmann::json j = {{"actor", r.actorRole},
                        {"action", actionName(r.action)},
                        {"target", r.target},
                        {"effect", effectName(r.effect)},
                        {"why", r.why}};
    if (r.effect == Effect::Constrained) {
      nlohmann::json cs = nlohmann::json::array();
      if ((r.constraints & kRequiresControl) != 0) cs.push_back("requires_control");
      if ((r.constraints & kWithinLocks) != 0) cs.push_back("within_locks");
      j["constraints"] = std::move(cs);
    }
    out.push_back(std::move(j));
  }
  return out;
}

}  // namespace lensroom::server
