// Stress suite, scene values (docs/stress.md): NaN, infinities and huge numbers in EVERY numeric
// field of a scene file are refused with a message naming the field's JSON pointer, never rendered.
// The field list is not written by hand: it is every number in a saved, fully resolved scene.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>

#include "renderer/core/scene_file.h"
#include "testkit/stress_cases.h"
#include "tests/support/json_numbers.h"
#include "tests/support/test_support.h"

using namespace lensroom;
using nlohmann::json;

namespace {

// A scene that uses every member sceneToJson writes: history entries and a trace (time-30-days),
// plus a sculpt solid, a context clip, a labels TF and a second light.
Scene richScene() {
  Scene s = stress::loadCase("time-30-days", test::artifactDir("stress-volumes"));
  Solid so;
  so.pose.position = {1.0, 2.0, 3.0};
  s.sculpt.saved.push_back(so);
  User& u = s.users[0];
  u.regions.contextClip = so;
  u.regions[Region::Sculpt] = u.regions[Region::Context];
  TransferFunction labels;
  labels.kind = TransferFunction::Kind::Labels;
  labels.labels[3] = {0.5, 0.5, 0.5, 0.5};
  labels.otherLabel = {0.1, 0.1, 0.1, 0.0};
  s.transferFunctions["labels"] = labels;
  s.lighting.lights.push_back({{0.3, 0.4, 0.5}, {0.9, 0.9, 0.9}});
  return s;
}

}  // namespace

TEST(StressSceneValues, EveryNumericFieldRefusesNanInfinityAndHugeNamingItsPointer) {
  const json doc = sceneToJson(richScene());
  const auto base = stress::caseDir();
  const auto loader = stress::stressLoader(test::artifactDir("stress-volumes"));
  // The unmodified document loads (so each refusal below is caused by the one value changed).
  ASSERT_NO_THROW(sceneFromJson(doc, base, loader));
  const std::vector<json::json_pointer> fields = test::numericFields(doc);
  // The saved scene has ~150 numbers; far fewer would mean the walk lost a section.
  ASSERT_GT(fields.size(), 120u);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double bad[] = {nan, kInf, -kInf, 1e300, -1e300, std::numeric_limits<double>::max()};
  std::set<std::string> accepted;
  for (const auto& f : fields) {
    const std::string leaf = f.to_string();
    const std::string parent = f.parent_pointer().to_string();
    const bool inNumberArray = doc[f.parent_pointer()].is_array();
    for (double v : bad) {
      json d = doc;
      d[f] = v;
      try {
        sceneFromJson(d, base, loader);
        accepted.insert(leaf + " = " + json(v).dump() + (std::isnan(v) ? " (NaN)" : ""));
      } catch (const SceneError& e) {
        const std::string msg = e.what();
        // The message names the field itself, or (for a vector, quaternion or matrix row whose
        // check is on the whole) the array holding it.
        const bool named =
            msg.rfind(leaf + ": ", 0) == 0 || (inNumberArray && msg.rfind(parent + ": ", 0) == 0);
        EXPECT_TRUE(named) << leaf << " = " << v << ": message \"" << msg << "\"";
      }
    }
  }
  std::string list;
  for (const auto& a : accepted) list += "\n  " + a;
  EXPECT_TRUE(accepted.empty()) << "accepted instead of refused:" << list;
}
