#pragma once
// The HUD's lines about what is on the screen: the patient and study (welcome.study, sent only to
// roles allowed to see them) and the label under the lens centre (state.users[].label).
// web/study.js is the same in JavaScript; tests/web/study_cases.json holds the two together.
#include <string>

#include <nlohmann/json.hpp>

namespace lensroom::client {

// DICOM's person name "FAMILY^GIVEN^MIDDLE^PREFIX^SUFFIX" as "FAMILY, GIVEN MIDDLE PREFIX SUFFIX"
// (empty parts dropped); anything else unchanged.
std::string dicomPersonName(const std::string& pn);
// "YYYYMMDD" as "YYYY-MM-DD"; anything else unchanged.
std::string dicomDate(const std::string& da);

// "patient DOE, JANE (12345)  2024-01-31  HEAD  series: AXIAL 1mm, T1 MPRAGE" from a welcome
// message; "" when it carries no study (or no patient and no series description).
std::string patientLine(const nlohmann::json& welcome);
// "label 17: Brodmann area 17" (no name: "label 17"), "no label here" (id 0), or "" when the
// user's state carries no label (a scene without a label map) or the user is not in the state.
std::string labelLine(const nlohmann::json& state, const std::string& userId);

}  // namespace lensroom::client
