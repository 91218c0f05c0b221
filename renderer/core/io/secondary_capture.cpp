// A DICOM Secondary Capture through GDCM's ImageWriter: the pixel module from a gdcm::Image, every
// other attribute set in its data set (ImageWriter fills only what is missing).
#include "renderer/core/io/secondary_capture.h"

#include <fmt/core.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <sstream>

#include <gdcmDataElement.h>
#include <gdcmDataSet.h>
#include <gdcmFile.h>
#include <gdcmImage.h>
#include <gdcmImageWriter.h>
#include <gdcmPhotometricInterpretation.h>
#include <gdcmPixelFormat.h>
#include <gdcmTransferSyntax.h>
#include <gdcmUIDGenerator.h>

namespace lensroom {

namespace {

constexpr const char* kSecondaryCaptureSop = "1.2.840.10008.5.1.4.1.1.7";

bool isUid(const std::string& s) {
  if (s.empty() || s.size() > 64 || s.front() == '.' || s.back() == '.') return false;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s[i] == '.' ? s[i - 1] == '.' : (s[i] < '0' || s[i] > '9')) return false;
  return true;
}

bool ascii(const std::string& s) {
  return std::all_of(s.begin(), s.end(),
                     [](char c) { return static_cast<unsigned char>(c) < 128; });
}

// Sets (or replaces) one element, padded to even length as PS3.5 requires (UI with NUL).
void put(gdcm::DataSet& ds, std::uint16_t group, std::uint16_t element, gdcm::VR vr,
         std::string value) {
  if (value.size() % 2) value += vr == gdcm::VR::UI ? '\0' : ' ';
  gdcm::DataElement de(gdcm::Tag(group, element));
  de.SetVR(vr);
  de.SetByteValue(value.data(), static_cast<std::uint32_t>(value.size()));
  ds.Replace(de);
}

}  // namespace

SecondaryCapture makeSecondaryCapture(const Image& image, const StudyInfo& study,
                                      const std::string& seriesDescription,
                                      const std::string& seriesInstanceUid) {
  if (image.width < 1 || image.height < 1 || image.width > 65535 || image.height > 65535)
    throw SecondaryCaptureError(
        fmt::format("a Secondary Capture needs an image of 1 to 65535 pixels a side, not {}x{}",
                    image.width, image.height));
  const std::size_t pixels = static_cast<std::size_t>(image.width) * image.height;
  if (image.rgba.size() != pixels * 4)
    throw SecondaryCaptureError(fmt::format("the {}x{} image holds {} bytes, not {} (RGBA)",
                                            image.width, image.height, image.rgba.size(),
                                            pixels * 4));
  if (!isUid(study.studyInstanceUid))
    throw SecondaryCaptureError(fmt::format(
        "a Secondary Capture needs the StudyInstanceUID of the study it belongs to; '{}' is not "
        "a UID",
        study.studyInstanceUid));
  if (!seriesInstanceUid.empty() && !isUid(seriesInstanceUid))
    throw SecondaryCaptureError(
        fmt::format("'{}' is not a series instance UID", seriesInstanceUid));
  // LO and PN hold at most 64 characters (PS3.5 6.2); DA is YYYYMMDD.
  for (const auto& [name, value, limit] :
       {std::tuple{"PatientName", &study.patientName, 64},
        std::tuple{"PatientID", &study.patientId, 64},
        std::tuple{"StudyDescription", &study.studyDescription, 64},
        std::tuple{"series description", &seriesDescription, 64},
        std::tuple{"StudyDate", &study.studyDate, 8}})
    if (value->size() > static_cast<std::size_t>(limit))
      throw SecondaryCaptureError(
          fmt::format("{} of {} characters: DICOM allows at most {}", name, value->size(), limit));

  SecondaryCapture out;
  gdcm::UIDGenerator uids;
  out.seriesInstanceUid = seriesInstanceUid.empty() ? uids.Generate() : seriesInstanceUid;
  out.sopInstanceUid = uids.Generate();

  gdcm::ImageWriter writer;
  gdcm::Image& img = writer.GetImage();
  img.SetNumberOfDimensions(2);
  img.SetDimension(0, static_cast<unsigned>(image.width));
  img.SetDimension(1, static_cast<unsigned>(image.height));
  img.SetPixelFormat(gdcm::PixelFormat(3, 8, 8, 7, 0));
  img.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::RGB);
  img.SetPlanarConfiguration(0);
  img.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
  std::vector<char> rgb(pixels * 3);
  for (std::size_t i = 0; i < pixels; ++i)
    for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = static_cast<char>(image.rgba[i * 4 + c]);
  gdcm::DataElement pixelData(gdcm::Tag(0x7fe0, 0x0010));
  pixelData.SetVR(gdcm::VR::OB);
  pixelData.SetByteValue(rgb.data(), static_cast<std::uint32_t>(rgb.size()));
  img.SetDataElement(pixelData);

  // Content date and time: now, local time.
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm local{};
  localtime_r(&now, &local);
  char date[16], time[16];
  std::strftime(date, sizeof date, "%Y%m%d", &local);
  std::strftime(time, sizeof time, "%H%M%S", &local);

  gdcm::DataSet& ds = writer.GetFile().GetDataSet();
  const bool utf8 = !ascii(study.patientName) || !ascii(study.patientId) ||
                    !ascii(study.studyDescription) || !ascii(seriesDescription);
  if (utf8) put(ds, 0x0008, 0x0005, gdcm::VR::CS, "ISO_IR 192");
  put(ds, 0x0008, 0x0008, gdcm::VR::CS, "DERIVED\\SECONDARY");
  put(ds, 0x0008, 0x0012, gdcm::VR::DA, date);  // InstanceCreationDate
  put(ds, 0x0008, 0x0013, gdcm::VR::TM, time);
  put(ds, 0x0008, 0x0016, gdcm::VR::UI, kSecondaryCaptureSop);
  put(ds, 0x0008, 0x0018, gdcm::VR::UI, out.sopInstanceUid);
  put(ds, 0x0008, 0x0020, gdcm::VR::DA, study.studyDate);
  put(ds, 0x0008, 0x0023, gdcm::VR::DA, date);  // ContentDate
  put(ds, 0x0008, 0x0030, gdcm::VR::TM, "");    // StudyTime (type 2: the study's is not known)
  put(ds, 0x0008, 0x0033, gdcm::VR::TM, time);  // ContentTime
  put(ds, 0x0008, 0x0050, gdcm::VR::SH, "");    // AccessionNumber (type 2)
  put(ds, 0x0008, 0x0060, gdcm::VR::CS, "OT");
  put(ds, 0x0008, 0x0064, gdcm::VR::CS, "WSD");  // ConversionType: workstation
  put(ds, 0x0008, 0x0090, gdcm::VR::PN, "");     // ReferringPhysicianName (type 2)
  if (!study.studyDescription.empty())
    put(ds, 0x0008, 0x1030, gdcm::VR::LO, study.studyDescription);
  put(ds, 0x0008, 0x103e, gdcm::VR::LO, seriesDescription);
  put(ds, 0x0010, 0x0010, gdcm::VR::PN, study.patientName);
  put(ds, 0x0010, 0x0020, gdcm::VR::LO, study.patientId);
  put(ds, 0x0010, 0x0030, gdcm::VR::DA, "");          // PatientBirthDate (type 2)
  put(ds, 0x0010, 0x0040, gdcm::VR::CS, "");          // PatientSex (type 2)
  put(ds, 0x0018, 0x1016, gdcm::VR::LO, "Lensroom");  // SecondaryCaptureDeviceManufacturer
  put(ds, 0x0020, 0x000d, gdcm::VR::UI, study.studyInstanceUid);
  put(ds, 0x0020, 0x000e, gdcm::VR::UI, out.seriesInstanceUid);
  put(ds, 0x0020, 0x0010, gdcm::VR::SH, "");  // StudyID (type 2)
  put(ds, 0x0020, 0x0011, gdcm::VR::IS, "");  // SeriesNumber (type 2)
  put(ds, 0x0020, 0x0013, gdcm::VR::IS, "1");
  put(ds, 0x0020, 0x0020, gdcm::VR::CS, "");  // PatientOrientation (type 2C)

  std::ostringstream stream(std::ios::binary);
  writer.SetStream(stream);
  if (!writer.Write()) throw SecondaryCaptureError("GDCM could not write the Secondary Capture");
  const std::string bytes = std::move(stream).str();
  out.bytes.assign(bytes.begin(), bytes.end());
  return out;
}

}  // namespace lensroom
