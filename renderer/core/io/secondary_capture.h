#pragma once
// A rendered view as a DICOM Secondary Capture (SOP class 1.2.840.10008.5.1.4.1.1.7), to store
// back into the study it shows (dicomwebStore in dicomweb.h). Written in process with GDCM: the
// object is ours, only files from outside are read in a child process.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "renderer/core/image.h"
#include "renderer/core/study_info.h"

namespace lensroom {

class SecondaryCaptureError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SecondaryCapture {
  std::vector<std::uint8_t> bytes;  // a DICOM Part-10 file, explicit VR little endian
  std::string seriesInstanceUid;    // new unless given
  std::string sopInstanceUid;       // new
};

// `image`'s RGB (alpha dropped; top row first) as 8-bit RGB, planar configuration 0, in the study
// of `study`: its StudyInstanceUID (required), PatientName, PatientID, StudyDate and
// StudyDescription; Modality OT, ConversionType WSD, ImageType DERIVED\SECONDARY, the series
// description given, content date and time now (local time), a new SOP Instance UID and a new
// Series Instance UID unless `seriesInstanceUid` is given (several captures in one series). Text
// is taken as UTF-8 (SpecificCharacterSet ISO_IR 192 when any is not ASCII). Throws
// SecondaryCaptureError for an empty image or one over 65535 pixels a side, a missing or malformed
// study UID, or a value too long for its DICOM type (64 characters).
SecondaryCapture makeSecondaryCapture(const Image& image, const StudyInfo& study,
                                      const std::string& seriesDescription,
                                      const std::string& seriesInstanceUid = {});

}  // namespace lensroom
