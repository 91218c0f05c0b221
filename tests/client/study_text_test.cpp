// The HUD's patient and label lines (client/study_text.h) against the table the browser viewer's
// web/study.js is held to as well (tests/web/study_cases.json).
#include <gtest/gtest.h>

#include "client/study_text.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

using nlohmann::json;

json table() {
  return json::parse(readFile(sourceDir() / "tests/web/study_cases.json"));
}

TEST(StudyText, TheSharedTableHolds) {
  const json t = table();
  int checked = 0;
  for (const auto& c : t["person_names"]) {
    EXPECT_EQ(client::dicomPersonName(c[0].get<std::string>()), c[1].get<std::string>()) << c;
    ++checked;
  }
  for (const auto& c : t["dates"]) {
    EXPECT_EQ(client::dicomDate(c[0].get<std::string>()), c[1].get<std::string>()) << c;
    ++checked;
  }
  for (const auto& c : t["patient_cases"]) {
    EXPECT_EQ(client::patientLine(c["welcome"]), c["line"].get<std::string>()) << c["name"];
    ++checked;
  }
  for (const auto& c : t["label_cases"]) {
    EXPECT_EQ(client::labelLine(c["state"], c["user"].get<std::string>()),
              c["line"].get<std::string>())
        << c["name"];
    ++checked;
  }
  EXPECT_GT(checked, 20);
}

}  // namespace
}  // namespace lensroom::test
