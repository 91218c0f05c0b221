#include "server/authority.h"

namespace lensroom::server {

const char* actionName(Action a) {
  switch (a) {
    case Action::MoveLens: return "move_lens";
    case Action::SetRegions: return "set_regions";
    case Action::SetView: return "set_view";
    case Action::WatchView: return "watch_view";
    case Action::LockDof: return "lock_dof";
    case Action::CopyLens: return "copy_lens";
    case Action::TakeControl: return "take_control";
    case Action::ReleaseControl: return "release_control";
    case Action::Sculpt: return "sculpt";
  }
  return "unknown";
}

const char* effectName(Effect e) {
  switch (e) {
    case Effect::Allow: return "allow";
    case Effect::Deny: return "deny";
    case Effect::Constrained: return "constrained";
  }
  return "deny";
}

std::string Rule::name() const { return actorRole + "." + actionName(action) + "." + target; }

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
      {"radiologist", A::SetRegions, "surgeon", C, ctl, "radiologist over surgeon, while in control"},
      {"radiologist", A::LockDof, "surgeon", C, ctl, "radiologist over surgeon, while in control"},
      {"radiologist", A::CopyLens, "surgeon", C, ctl, "radiologist over surgeon, while in control"},
      {"radiologist", A::SetView, "surgeon", N, 0, "a surgeon's camera is the surgeon's own"},
      {"radiologist", A::WatchView, "surgeon", Y, 0, "views may be watched"},
      {"radiologist", A::WatchView, "radiologist", Y, 0, "views may be watched"},
      {"radiologist", A::MoveLens, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"radiologist", A::TakeControl, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"radiologist", A::Sculpt, "session", Y, 0, "shared sculpt region"},
      {"radiologist", A::SetView, "session", Y, 0, "bird's-eye camera"},
      {"radiologist", A::WatchView, "session", Y, 0, "bird's-eye view"},
      // Surgeon: own lens within the locks its controller set; watches others; never acts on them.
      {"surgeon", A::MoveLens, "self", C, lk, "moves within the locks set by its controller"},
      {"surgeon", A::SetRegions, "self", Y, 0, "own regions"},
      {"surgeon", A::SetView, "self", Y, 0, "own view"},
      {"surgeon", A::WatchView, "self", Y, 0, "own view"},
      {"surgeon", A::LockDof, "self", N, 0, "a surgeon's locks are set by the radiologist in control"},
      {"surgeon", A::MoveLens, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::TakeControl, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::LockDof, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::CopyLens, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::SetRegions, "radiologist", N, 0, "nobody acts on a radiologist's lens"},
      {"surgeon", A::WatchView, "radiologist", Y, 0, "views may be watched"},
      {"surgeon", A::WatchView, "surgeon", Y, 0, "views may be watched"},
      {"surgeon", A::Sculpt, "session", Y, 0, "shared sculpt region"},
      {"surgeon", A::SetView, "session", Y, 0, "bird's-eye camera"},
      {"surgeon", A::WatchView, "session", Y, 0, "bird's-eye view"},
      // Observer: watches every view, changes nothing.
      {"observer", A::WatchView, "radiologist", Y, 0, "observers watch"},
      {"observer", A::WatchView, "surgeon", Y, 0, "observers watch"},
      {"observer", A::WatchView, "session", Y, 0, "observers watch"},
      {"observer", A::Sculpt, "session", N, 0, "observers only watch"},
      {"observer", A::SetView, "session", N, 0, "observers only watch"},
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

}  // namespace lensroom::server
