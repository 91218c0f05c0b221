// The authority table alone (pure): who may do what to whom, and the rule each answer names.
#include <gtest/gtest.h>

#include "server/authority.h"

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

}  // namespace
}  // namespace lensroom::server
