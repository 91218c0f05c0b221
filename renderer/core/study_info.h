#pragma once
// Who and what a dataset shows, as its file says: the DICOM patient, study and series attributes
// (empty for formats that carry none, such as NIfTI). Plain data shared by the loaders, the scene
// and the server, which sends it in `welcome` only to roles allowed to see it.
#include <string>

namespace lensroom {

struct StudyInfo {
  std::string modality;             // (0008,0060): "CT", "MR", "PT", "SEG", ...; "" when unknown
  std::string patientName;          // (0010,0010), DICOM PN with '^' between the name's parts
  std::string patientId;            // (0010,0020)
  std::string studyDate;            // (0008,0020), YYYYMMDD
  std::string studyDescription;     // (0008,1030)
  std::string seriesDescription;    // (0008,103E)
  std::string studyInstanceUid;     // (0020,000D)
  std::string seriesInstanceUid;    // (0020,000E)
  std::string frameOfReferenceUid;  // (0020,0052)

  bool empty() const { return *this == StudyInfo{}; }
  bool operator==(const StudyInfo&) const = default;
};

}  // namespace lensroom
