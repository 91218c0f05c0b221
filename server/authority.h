#pragma once
// Who may do what to whom: ONE table of (actor role, action, target) -> allow / deny /
// constrained, looked up in one place (Session::authorize). Every refusal names the rule it came
// from, e.g. "surgeon.move_lens.radiologist: nobody acts on a radiologist's lens".
// Pure data and lookups: no threads, no state (the control and lock state lives in the session).
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace lensroom {
class JsonReader;
}

namespace lensroom::server {

enum class Action {
  // Each input is authorised for its own action AND for every effect it has (Session::gate): a
  // preset that moves a lens also needs move_lens on it, one that saves sculpt poses sculpt.
  MoveLens,     // lens_pose, lens_nudge; any change of a lens's pose, shape or size
  SetRegions,   // set_assignment, set_preset, slice_scroll, trace
  SetView,      // camera, viewport of a user's view
  SetBirdseye,  // camera, viewport of the shared bird's-eye view (target: the session)
  WatchView,    // subscribe to the target's view
  LockDof,      // lock
  CopyLens,     // copy_lens (the actor's lens onto the target's)
  TakeControl,
  ReleaseControl,
  Sculpt,     // sculpt save / undo / redo / clear (target: the session)
  StoreView,  // store_view: a view's image into the study in the PACS (target: the session)
};
const char* actionName(Action a);
std::optional<Action> actionFromName(const std::string& name);

enum class Effect { Allow, Deny, Constrained };
const char* effectName(Effect e);

// What "constrained" means for a rule (bits; several may apply).
enum Constraint : unsigned {
  kRequiresControl = 1u << 0,  // only while the actor holds control of the target's lens
  kWithinLocks = 1u << 1,      // only the target lens's unlocked degrees of freedom
};

// Target keys: "self" (the actor's own lens or view), a role name (another user of that role),
// "session" (the shared state: sculpt region, bird's-eye view).
inline constexpr const char* kTargetSelf = "self";
inline constexpr const char* kTargetSession = "session";

struct Rule {
  std::string actorRole;
  Action action = Action::MoveLens;
  std::string target;
  Effect effect = Effect::Deny;
  unsigned constraints = 0;
  std::string why;  // one line for people: the reason an error carries

  std::string name() const;  // "<actor>.<action>.<target>"
};

class AuthorityTable {
 public:
  // Radiologist over surgeon; nobody over the radiologist; observers only watch.
  static AuthorityTable defaults();

  explicit AuthorityTable(std::vector<Rule> rules) : rules_(std::move(rules)) {}
  // The defaults with `overrides` applied: a rule of the same triple is replaced in place, a new
  // triple is added (a config's "authority" array, README "Server").
  static AuthorityTable withOverrides(const std::vector<Rule>& overrides);
  // The rule for the triple; a triple the table does not list is denied by the rule named
  // "<actor>.<action>.<target>" with the reason "not in the authority table".
  Rule lookup(const std::string& actorRole, Action action, const std::string& target) const;
  const std::vector<Rule>& rules() const { return rules_; }

 private:
  std::vector<Rule> rules_;
};

// A config's "authority" array: entries {"actor", "action", "target", "effect", "constraints"?,
// "why"?}. Every entry is validated (known role, action and target; constraints exactly when the
// effect is constrained, and only where they can hold; no triple twice) and a mistake throws
// JsonPathError naming the entry's member, e.g. "/authority/2/action: unknown action \"fly\"".
std::vector<Rule> authorityRulesFromJson(const JsonReader& array);
nlohmann::json authorityRulesToJson(
    const std::vector<Rule>& rules);  // the inverse (journal header)

}  // namespace lensroom::server
