#pragma once
// Hand-written files for the loader tests, byte by byte from the format specifications (NIfTI-1
// and NIfTI-2 header layouts, DICOM PS3.5 explicit VR little endian), so that the loaders are
// checked against an encoder that shares no code with the libraries they use.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace lensroom::test {

inline std::filesystem::path scratchDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("lensroom-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline void writeBytes(const std::filesystem::path& p, const std::vector<unsigned char>& bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

inline std::vector<unsigned char> readBytes(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// Little/big-endian field writer into a fixed buffer.
struct Bytes {
  std::vector<unsigned char> b;
  bool big = false;
  explicit Bytes(std::size_t n, bool bigEndian = false) : b(n, 0), big(bigEndian) {}
  template <class T>
  void put(std::size_t at, T v) {
    unsigned char tmp[sizeof(T)];
    std::memcpy(tmp, &v, sizeof(T));
    for (std::size_t i = 0; i < sizeof(T); ++i) b[at + i] = big ? tmp[sizeof(T) - 1 - i] : tmp[i];
  }
  void putText(std::size_t at, const char* s, std::size_t n) { std::memcpy(&b[at], s, n); }
  template <class T>
  void append(T v) {
    const std::size_t at = b.size();
    b.resize(at + sizeof(T));
    put(at, v);
  }
};

struct Nifti1Spec {
  short dims[3] = {2, 3, 4};
  short nt = 1;
  short datatype = 4;  // int16
  short bitpix = 16;
  float pixdim[3] = {1, 1, 1};
  float qfac = 1;
  float slope = 0, inter = 0;
  short qformCode = 0, sformCode = 0;
  float quatern[6] = {0, 0, 0, 0, 0, 0};  // b, c, d, qx, qy, qz
  float srow[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  bool bigEndian = false;
};

// A single-file NIfTI-1 (.nii): 348-byte header, 4 zero extension bytes, data at 352.
inline std::vector<unsigned char> nifti1(const Nifti1Spec& s,
                                         const std::vector<unsigned char>& data) {
  Bytes h(352, s.bigEndian);
  h.put<int>(0, 348);
  h.put<short>(40, s.nt > 1 ? 4 : 3);
  for (int d = 0; d < 3; ++d) h.put<short>(42 + 2 * d, s.dims[d]);
  h.put<short>(48, s.nt);
  h.put<short>(50, 1);
  h.put<short>(52, 1);
  h.put<short>(54, 1);
  h.put<short>(70, s.datatype);
  h.put<short>(72, s.bitpix);
  h.put<float>(76, s.qfac);
  for (int d = 0; d < 3; ++d) h.put<float>(80 + 4 * d, s.pixdim[d]);
  h.put<float>(108, 352.0f);
  h.put<float>(112, s.slope);
  h.put<float>(116, s.inter);
  h.put<short>(252, s.qformCode);
  h.put<short>(254, s.sformCode);
  for (int q = 0; q < 6; ++q) h.put<float>(256 + 4 * q, s.quatern[q]);
  for (int r = 0; r < 12; ++r) h.put<float>(280 + 4 * r, s.srow[r]);
  h.putText(344, "n+1\0", 4);
  h.b.insert(h.b.end(), data.begin(), data.end());
  return h.b;
}

// A single-file NIfTI-2: 540-byte header, 4 extension bytes, data at 544. sform only.
inline std::vector<unsigned char> nifti2(const std::int64_t dims[3], short datatype, short bitpix,
                                         const double srow[12],
                                         const std::vector<unsigned char>& data) {
  Bytes h(544);
  h.put<int>(0, 540);
  h.putText(4, "n+2\0\r\n\032\n", 8);
  h.put<short>(12, datatype);
  h.put<short>(14, bitpix);
  h.put<std::int64_t>(16, 3);
  for (int d = 0; d < 3; ++d) h.put<std::int64_t>(24 + 8 * d, dims[d]);
  for (int d = 3; d < 7; ++d) h.put<std::int64_t>(24 + 8 * d, 1);
  h.put<double>(104, 1.0);
  for (int d = 0; d < 3; ++d) h.put<double>(112 + 8 * d, 1.0);
  h.put<std::int64_t>(168, 544);
  h.put<int>(344, 0);  // qform_code
  h.put<int>(348, 1);  // sform_code
  for (int r = 0; r < 12; ++r) h.put<double>(400 + 8 * r, srow[r]);
  h.put<int>(500, 2);  // xyzt_units: mm
  h.b.insert(h.b.end(), data.begin(), data.end());
  return h.b;
}

// DICOM explicit VR little endian, one CT slice of int16 pixels.
struct DicomSlice {
  std::string seriesUid = "1.2.826.0.1.3680043.2.1125.1";
  std::string position = "0\\0\\0";              // ImagePositionPatient
  std::string orientation = "1\\0\\0\\0\\1\\0";  // ImageOrientationPatient
  std::string spacing = "0.5\\0.5";              // PixelSpacing (row, column)
  std::string slope = "1", intercept = "-1024";
  std::uint16_t rows = 4, cols = 3;
  std::vector<std::int16_t> pixels;       // rows*cols; empty: no PixelData
  bool image = true;                      // false: no image attributes at all
  std::uint32_t pixelLengthOverride = 0;  // a lying PixelData length
};

inline void dicomElement(Bytes& out, std::uint16_t group, std::uint16_t element, const char* vr,
                         std::string value) {
  if (value.size() % 2) value += (std::string(vr) == "UI") ? '\0' : ' ';
  out.append(group);
  out.append(element);
  out.b.push_back(static_cast<unsigned char>(vr[0]));
  out.b.push_back(static_cast<unsigned char>(vr[1]));
  out.append(static_cast<std::uint16_t>(value.size()));
  out.b.insert(out.b.end(), value.begin(), value.end());
}

inline void dicomUS(Bytes& out, std::uint16_t group, std::uint16_t element, std::uint16_t v) {
  out.append(group);
  out.append(element);
  out.b.push_back('U');
  out.b.push_back('S');
  out.append(static_cast<std::uint16_t>(2));
  out.append(v);
}

inline std::vector<unsigned char> dicom(const DicomSlice& s, int instance) {
  Bytes out(128);
  out.b.insert(out.b.end(), {'D', 'I', 'C', 'M'});
  const std::string sopClass =
      s.image ? "1.2.840.10008.5.1.4.1.1.2" : "1.2.840.10008.5.1.4.1.1.88.11";
  const std::string sop = s.seriesUid + "." + std::to_string(instance);
  // File meta group with its length.
  Bytes meta(0);
  meta.b.insert(meta.b.end(), {0x02, 0x00, 0x01, 0x00, 'O', 'B', 0, 0, 2, 0, 0, 0, 0, 1});
  dicomElement(meta, 0x0002, 0x0002, "UI", sopClass);
  dicomElement(meta, 0x0002, 0x0003, "UI", sop);
  dicomElement(meta, 0x0002, 0x0010, "UI", "1.2.840.10008.1.2.1");
  dicomElement(meta, 0x0002, 0x0012, "UI", "1.2.826.0.1.3680043.2.1125.99");
  dicomElement(out, 0x0002, 0x0000, "UL", "");
  out.b.resize(out.b.size() - 2);
  out.append(static_cast<std::uint16_t>(4));
  out.append(static_cast<std::uint32_t>(meta.b.size()));
  out.b.insert(out.b.end(), meta.b.begin(), meta.b.end());
  dicomElement(out, 0x0008, 0x0016, "UI", sopClass);
  dicomElement(out, 0x0008, 0x0018, "UI", sop);
  dicomElement(out, 0x0008, 0x0060, "CS", s.image ? "CT" : "SR");
  dicomElement(out, 0x0020, 0x000d, "UI", "1.2.826.0.1.3680043.2.1125.7");
  dicomElement(out, 0x0020, 0x000e, "UI", s.seriesUid);
  dicomElement(out, 0x0020, 0x0013, "IS", std::to_string(instance));
  if (s.image) {
    dicomElement(out, 0x0020, 0x0032, "DS", s.position);
    dicomElement(out, 0x0020, 0x0037, "DS", s.orientation);
    dicomUS(out, 0x0028, 0x0002, 1);
    dicomElement(out, 0x0028, 0x0004, "CS", "MONOCHROME2");
    dicomUS(out, 0x0028, 0x0010, s.rows);
    dicomUS(out, 0x0028, 0x0011, s.cols);
    dicomElement(out, 0x0028, 0x0030, "DS", s.spacing);
    dicomUS(out, 0x0028, 0x0100, 16);
    dicomUS(out, 0x0028, 0x0101, 16);
    dicomUS(out, 0x0028, 0x0102, 15);
    dicomUS(out, 0x0028, 0x0103, 1);
    dicomElement(out, 0x0028, 0x1052, "DS", s.intercept);
    dicomElement(out, 0x0028, 0x1053, "DS", s.slope);
    if (!s.pixels.empty()) {
      out.append(static_cast<std::uint16_t>(0x7fe0));
      out.append(static_cast<std::uint16_t>(0x0010));
      out.b.insert(out.b.end(), {'O', 'W', 0, 0});
      const auto len = static_cast<std::uint32_t>(s.pixels.size() * 2);
      out.append(s.pixelLengthOverride ? s.pixelLengthOverride : len);
      for (std::int16_t p : s.pixels) out.append(p);
    }
  }
  return out.b;
}

}  // namespace lensroom::test
