// Stress suite, protocol values (docs/stress.md): NaN, infinities and huge numbers in every numeric
// field of every client message are refused with BadField (or BadQuaternion) naming the field,
// never applied. The fields are found by walking one complete, valid message of each type.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "protocol/messages.h"
#include "tests/support/json_numbers.h"

using namespace lensroom::protocol;
using nlohmann::json;

namespace {

// One valid message of every type that carries numbers, every numeric member present.
const char* const kMessages[] = {
    R"({"type":"hello","seq":1,"protocol":1,"token":"abcdefgh","name":"a"})",
    R"({"type":"lens_pose","seq":2,"position":[1,2,3],"orientation":[1,0,0,0],"device_time_us":5})",
    R"({"type":"lens_nudge","seq":3,"translate_mm":[1,0,0],"rotate_rad":[0,0.1,0]})",
    R"({"type":"slice_scroll","seq":4,"delta":0.1})",
    R"({"type":"slice_scroll","seq":5,"depth":0.5})",
    R"({"type":"set_assignment","seq":6,"region":"focus","slice_depth":0.5,"subvolume":[0.2,0.4]})",
    R"({"type":"trace","seq":7,"span_s":2,"w_user":0.3})",
    R"({"type":"camera","seq":8,"eye":[0,-300,0],"target":[0,0,0],"up":[0,0,1],"fov_y_deg":30,"ortho_height_mm":200})",
    R"({"type":"viewport","seq":9,"width":64,"height":48})",
};

}  // namespace

TEST(StressMessages, EveryNumericFieldRefusesNanInfinityAndHuge) {
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity(),
                        1e300,
                        -1e300,
                        std::numeric_limits<double>::max()};
  int fieldsSeen = 0;
  for (const char* text : kMessages) {
    const json doc = json::parse(text);
    ASSERT_TRUE(parseClientDocument(doc).message) << text;  // valid as written
    const std::vector<json::json_pointer> fields = lensroom::test::numericFields(doc);
    for (const auto& f : fields) {
      ++fieldsSeen;
      const std::string leaf = f.to_string(), parent = f.parent_pointer().to_string();
      for (double v : bad) {
        json d = doc;
        d[f] = v;
        const ParseResult r = parseClientDocument(d);
        ASSERT_FALSE(r.message) << text << ": " << leaf << " = " << v << " was accepted";
        EXPECT_TRUE(r.error.code == ErrorCode::BadField || r.error.code == ErrorCode::BadQuaternion)
            << leaf << " = " << v << ": " << errorCodeName(r.error.code);
        // The field itself, or the vector / quaternion holding it (its check is on the whole).
        EXPECT_TRUE(r.error.field == leaf ||
                    (doc[f.parent_pointer()].is_array() && r.error.field == parent))
            << leaf << " = " << v << ": field \"" << r.error.field << "\", " << r.error.message;
        EXPECT_FALSE(r.error.message.empty());
      }
    }
  }
  // 44 numbers in the messages above; another count means the walk lost or invented some.
  EXPECT_EQ(fieldsSeen, 44);
}
