// DICOM series through GDCM: a file, a directory (searched recursively) or a DICOMDIR. Files are
// grouped by SeriesInstanceUID, slices ordered along the slice normal (ImageOrientationPatient's
// row x column) by their ImagePositionPatient, RescaleSlope/Intercept applied per slice (CT in HU),
// and DICOM's LPS world converted to RAS. GDCM's ImageReader decodes every transfer syntax it
// supports (JPEG, JPEG-LS, JPEG 2000, RLE, deflate).
//
// Geometry checks: mixed orientations, mixed slice sizes, duplicate positions, missing slices and
// unequal spacing are refused naming the files; a gantry tilt (slices stepping off the normal) is
// kept exactly, as a sheared worldFromVoxel whose k column is the real slice-to-slice step.
#include <fmt/core.h>
#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <sstream>

#include <gdcmDirectory.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmMediaStorage.h>
#include <gdcmReader.h>
#include <gdcmScanner.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmTrace.h>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;

namespace lensroom::io {

namespace {
const gdcm::Tag kSeriesUid(0x0020, 0x000e), kSeriesDescription(0x0008, 0x103e),
    kModality(0x0008, 0x0060), kPosition(0x0020, 0x0032), kOrientation(0x0020, 0x0037),
    kRows(0x0028, 0x0010), kColumns(0x0028, 0x0011), kFrames(0x0028, 0x0008),
    kMediaStorage(0x0002, 0x0002), kSliceThickness(0x0018, 0x0050), kSpacingBetween(0x0018, 0x0088),
    kPatientName(0x0010, 0x0010), kPatientId(0x0010, 0x0020), kStudyDate(0x0008, 0x0020),
    kStudyDescription(0x0008, 0x1030), kStudyUid(0x0020, 0x000d),
    kFrameOfReferenceUid(0x0020, 0x0052);
// The most one DICOM file may hold (it is read whole, then decoded): 2 GiB, or the memory budget
// when that is smaller.
constexpr std::uintmax_t kMaxDicomFileBytes = std::uintmax_t{2} << 30;
std::string overFileLimit(std::uintmax_t size, std::uintmax_t limit) {
  return fmt::format(
      "{} bytes, over the limit of {} bytes per DICOM file (2 GiB, or the memory "
      "budget when smaller)",
      size, limit);
}
const glm::dmat4 kRasFromLps(glm::dvec4(-1, 0, 0, 0), glm::dvec4(0, -1, 0, 0),
                             glm::dvec4(0, 0, 1, 0), glm::dvec4(0, 0, 0, 1));

std::string trim(const char* s) {
  if (!s) return {};
  std::string out(s);
  while (!out.empty() && (out.back() == ' ' || out.back() == '\0')) out.pop_back();
  std::size_t b = 0;
  while (b < out.size() && out[b] == ' ') ++b;
  return out.substr(b);
}

// "a\b\c" -> doubles; false when a value is missing or not a number.
bool parseNumbers(const std::string& s, std::vector<double>& out, std::size_t want) {
  out.clear();
  std::stringstream ss(s);
  std::string tok;
  while (std::getline(ss, tok, '\\')) {
    char* end = nullptr;
    const std::string t = trim(tok.c_str());
    const double v = std::strtod(t.c_str(), &end);
    if (t.empty() || end == t.c_str() || !std::isfinite(v)) return false;
    out.push_back(v);
  }
  return out.size() == want;
}

// A DICOMDIR names its files by ReferencedFileID, relative to its own folder. Every entry must
// resolve (symlinks followed) to a regular file inside that folder: an absolute ID, "..", or a
// link pointing elsewhere would let a DICOMDIR make the server read any file (/dev/zero: forever).
std::vector<std::string> filesOfDicomdir(const fs::path& dicomdir, std::uintmax_t maxFileBytes) {
  gdcm::Reader reader;
  reader.SetFileName(dicomdir.string().c_str());
  if (!reader.Read()) fail(dicomdir, "not a readable DICOMDIR");
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  const gdcm::Tag records(0x0004, 0x1220), fileId(0x0004, 0x1500);
  if (!ds.FindDataElement(records)) fail(dicomdir, "DICOMDIR without a directory record sequence");
  gdcm::SmartPointer<gdcm::SequenceOfItems> sq = ds.GetDataElement(records).GetValueAsSQ();
  std::vector<std::string> files;
  if (!sq) return files;
  std::error_code ec;
  const fs::path folder = fs::canonical(fs::absolute(dicomdir, ec).parent_path(), ec);
  if (ec) fail(dicomdir, "cannot resolve the DICOMDIR's folder: " + ec.message());
  for (gdcm::SequenceOfItems::SizeType i = 1; i <= sq->GetNumberOfItems(); ++i) {
    const gdcm::DataSet& item = sq->GetItem(i).GetNestedDataSet();
    if (!item.FindDataElement(fileId)) continue;
    const gdcm::ByteValue* bv = item.GetDataElement(fileId).GetByteValue();
    if (!bv) continue;
    const std::string id = trim(std::string(bv->GetPointer(), bv->GetLength()).c_str());
    auto refuse = [&](const std::string& why) {
      fail(dicomdir, fmt::format("directory record {}: ReferencedFileID '{}' {}", i, id, why));
    };
    fs::path p = folder;
    std::stringstream ss(id);
    std::string part;
    while (std::getline(ss, part, '\\')) {
      part = trim(part.c_str());
      if (part.empty()) continue;
      if (fs::path(part).has_root_path())
        refuse("is an absolute path; it must be relative to the DICOMDIR's folder");
      p /= part;
    }
    const fs::path real = fs::canonical(p, ec);
    if (ec) refuse(fmt::format("names {}, which cannot be opened: {}", p.string(), ec.message()));
    const fs::path rel = real.lexically_relative(folder);
    if (rel.empty() || *rel.begin() == "..")
      refuse(fmt::format("resolves to {}, outside the DICOMDIR's folder {}", real.string(),
                         folder.string()));
    const auto status = fs::status(real, ec);
    if (ec || !fs::is_regular_file(status))
      refuse(fmt::format("resolves to {}, which is not a regular file", real.string()));
    const auto size = fs::file_size(real, ec);
    if (ec || size > maxFileBytes)
      refuse(fmt::format("resolves to {} of {}", real.string(), overFileLimit(size, maxFileBytes)));
    files.push_back(real.string());
  }
  return files;
}

struct Slice {
  std::string file;
  glm::dvec3 position{0.0};
  bool hasPosition = false;
  double along = 0.0;  // position projected on the slice normal
};

bool voxelTypeFor(const gdcm::PixelFormat& pf, VoxelType& out) {
  switch (pf.GetScalarType()) {
    case gdcm::PixelFormat::UINT8:
      out = VoxelType::UInt8;
      return true;
    case gdcm::PixelFormat::INT8:
      out = VoxelType::Int8;
      return true;
    case gdcm::PixelFormat::UINT12:
    case gdcm::PixelFormat::UINT16:
      out = VoxelType::UInt16;
      return pf.GetBitsAllocated() == 16;
    case gdcm::PixelFormat::INT12:
    case gdcm::PixelFormat::INT16:
      out = VoxelType::Int16;
      return pf.GetBitsAllocated() == 16;
    case gdcm::PixelFormat::UINT32:
      out = VoxelType::UInt32;
      return true;
    case gdcm::PixelFormat::INT32:
      out = VoxelType::Int32;
      return true;
    case gdcm::PixelFormat::FLOAT32:
      out = VoxelType::Float32;
      return true;
    case gdcm::PixelFormat::FLOAT64:
      out = VoxelType::Float64;
      return true;
    default:
      return false;
  }
}

// One decoded file: its frames' samples appended to `dst` as float in data units.
struct Decoded {
  unsigned cols = 0, rows = 0, frames = 0;
  glm::dvec3 rowDir{1, 0, 0}, colDir{0, 1, 0}, origin{0.0};
  glm::dvec3 spacing{1.0};
  double slope = 1.0, intercept = 0.0;
  VoxelType type = VoxelType::UInt16;
};

// Debian's GDCM is built with assertions: a SamplesPerPixel other than 1, 3 or 4 aborts the
// process inside ImageReader::Read(). The element is read first (the data set up to it only).
void checkSamplesPerPixel(const std::string& file) {
  gdcm::Reader pre;
  pre.SetFileName(file.c_str());
  const std::set<gdcm::Tag> skip;
  // A file this pass cannot read (a deflated data set, say) is left to ImageReader to judge.
  if (!pre.ReadUpToTag(gdcm::Tag(0x0028, 0x0003), skip)) return;
  const gdcm::DataSet& ds = pre.GetFile().GetDataSet();
  const gdcm::Tag kSamplesPerPixel(0x0028, 0x0002);
  if (!ds.FindDataElement(kSamplesPerPixel)) return;  // absent: GDCM assumes 1
  const gdcm::ByteValue* bv = ds.GetDataElement(kSamplesPerPixel).GetByteValue();
  const char* bytes = bv != nullptr ? bv->GetPointer() : nullptr;
  if (bytes == nullptr || bv->GetLength() != 2)
    fail(file, "SamplesPerPixel (0028,0002) is not one 16-bit value");
  // Either byte order (a big-endian data set keeps its bytes here); 3 and 4 (colour) reach the
  // check after decoding, which names them.
  const auto b0 = static_cast<unsigned char>(bytes[0]), b1 = static_cast<unsigned char>(bytes[1]);
  auto usable = [](unsigned v) { return v == 1 || v == 3 || v == 4; };
  const unsigned little = (b1 << 8u) | b0, big = (b0 << 8u) | b1;
  if (!usable(little) && !usable(big)) {
    fail(file, fmt::format("{} samples per pixel: only scalar images are volumes", little));
  }
}

Decoded decode(const std::string& file, std::vector<float>* dst, std::size_t budget) {
  checkSamplesPerPixel(file);
  gdcm::ImageReader reader;
  reader.SetFileName(file.c_str());
  if (!reader.Read())
    fail(file,
         "GDCM cannot read this file as a DICOM image (corrupt, truncated, or no pixel data)");
  const gdcm::Image& image = reader.GetImage();
  Decoded d;
  const gdcm::PixelFormat& pf = image.GetPixelFormat();
  if (pf.GetSamplesPerPixel() != 1)
    fail(file, fmt::format("{} samples per pixel (colour image): only scalar images are volumes",
                           pf.GetSamplesPerPixel()));
  if (!voxelTypeFor(pf, d.type))
    fail(file, fmt::format("unsupported pixel format ({} bits allocated, {})",
                           pf.GetBitsAllocated(), pf.GetScalarTypeAsString()));
  d.cols = image.GetDimension(0);
  d.rows = image.GetDimension(1);
  d.frames = image.GetNumberOfDimensions() > 2 ? image.GetDimension(2) : 1;
  if (d.cols == 0 || d.rows == 0 || d.frames == 0) fail(file, "image with a zero dimension");
  const double* dc = image.GetDirectionCosines();
  const double* org = image.GetOrigin();
  const double* sp = image.GetSpacing();
  d.rowDir = {dc[0], dc[1], dc[2]};
  d.colDir = {dc[3], dc[4], dc[5]};
  d.origin = {org[0], org[1], org[2]};
  d.spacing = {sp[0], sp[1], image.GetNumberOfDimensions() > 2 ? sp[2] : 1.0};
  d.slope = image.GetSlope();
  d.intercept = image.GetIntercept();
  if (!std::isfinite(d.slope) || !std::isfinite(d.intercept) || d.slope == 0.0)
    fail(file, fmt::format("invalid RescaleSlope/RescaleIntercept ({}, {})", d.slope, d.intercept));
  if (!dst) return d;
  const std::size_t count = std::size_t{d.cols} * d.rows * d.frames;
  if (static_cast<double>(dst->size() + count) * sizeof(float) > static_cast<double>(budget))
    fail(file, "decoded slices exceed the memory budget");
  const unsigned long length = image.GetBufferLength();
  if (length != count * bytesPerSample(d.type))
    fail(file, fmt::format("pixel buffer of {} bytes does not match {}x{}x{} samples", length,
                           d.cols, d.rows, d.frames));
  // Uncompressed pixel data shorter than the header promises (GDCM pads it with zeros): refuse.
  const gdcm::DataElement& pixelData = image.GetDataElement();
  if (!pixelData.GetSequenceOfFragments()) {
    const gdcm::ByteValue* bv = pixelData.GetByteValue();
    const std::size_t stored = std::size_t{d.cols} * d.rows * d.frames * pf.GetPixelSize();
    const std::size_t have = bv ? static_cast<std::size_t>(bv->GetLength()) : 0;
    if (have < stored)
      fail(file, fmt::format("pixel data holds {} bytes but {}x{}x{} samples need {} (truncated, "
                             "or Rows/Columns larger than the data)",
                             have, d.cols, d.rows, d.frames, stored));
  }
  std::vector<char> raw(length);
  if (!image.GetBuffer(raw.data()))
    fail(file, "pixel data could not be decoded (truncated or corrupt, or an unsupported codec)");
  const std::size_t at = dst->size();
  dst->resize(at + count);
  const bool scaled = d.slope != 1.0 || d.intercept != 0.0;
  convertSamples(d.type, raw.data(), count, dst->data() + at, scaled, d.slope, d.intercept);
  return d;
}

// GDCM (as Debian builds it) aborts on an assertion for some truncated files instead of failing,
// so every Part-10 file (preamble + "DICM") is walked here first (a clear message for the common
// case; loadDicom's child process contains the rest): each element's length must fit
// in the file, through sequences and encapsulated pixel data. Returns "" when sound, else why not;
// files without the DICM magic are left to GDCM ("" as well).
class StructureWalker {
 public:
  StructureWalker(const unsigned char* data, std::size_t size) : d_(data), n_(size) {}

  std::string walk() {
    if (n_ < 132 || std::memcmp(d_ + 128, "DICM", 4) != 0) return {};
    std::size_t at = 132;
    std::string ts;
    // File meta: explicit VR little endian, group 0002.
    while (at + 8 <= n_ && u16(at, false) == 0x0002) {
      const std::size_t start = at;
      std::uint32_t len;
      if (!header(at, true, false, len)) return error_;
      if (len == kUndefined)
        return fmt::format("file meta element at offset {} has undefined length", start);
      if (len > n_ - at) return truncated(start, len);
      if (u16(start + 2, false) == 0x0010) ts.assign(reinterpret_cast<const char*>(d_ + at), len);
      at += len;
    }
    while (!ts.empty() && (ts.back() == '\0' || ts.back() == ' ')) ts.pop_back();
    if (ts == "1.2.840.10008.1.2.1.99") return {};  // deflated: GDCM inflates and checks it
    explicit_ = ts != "1.2.840.10008.1.2";
    big_ = ts == "1.2.840.10008.1.2.2";
    return dataset(at, n_, 0) ? std::string() : error_;
  }

 private:
  static constexpr std::uint32_t kUndefined = 0xffffffffu;

  std::uint16_t u16(std::size_t at, bool big) const {
    return big ? static_cast<std::uint16_t>(d_[at] << 8 | d_[at + 1])
               : static_cast<std::uint16_t>(d_[at] | d_[at + 1] << 8);
  }
  std::uint32_t u32(std::size_t at, bool big) const {
    return big ? (std::uint32_t{u16(at, true)} << 16 | u16(at + 2, true))
               : (std::uint32_t{u16(at + 2, false)} << 16 | u16(at, false));
  }
  std::string truncated(std::size_t at, std::uint64_t len) const {
    return fmt::format(
        "truncated or corrupt: the element at offset {} claims {} bytes but the file "
        "ends after {}",
        at, len, n_);
  }
  // Reads tag + VR + length at `at`, advancing past them.
  bool header(std::size_t& at, bool isExplicit, bool big, std::uint32_t& len) {
    if (at + 8 > n_) return (error_ = truncated(at, 8)), false;
    const std::uint16_t group = u16(at, big);
    if (group == 0xfffe) {  // item and delimiters: always tag + 4-byte length
      len = u32(at + 4, big);
      at += 8;
      return true;
    }
    if (!isExplicit) {
      len = u32(at + 4, big);
      at += 8;
      return true;
    }
    const char vr[3] = {static_cast<char>(d_[at + 4]), static_cast<char>(d_[at + 5]), 0};
    static const char* kLong[] = {"OB", "OW", "OF", "SQ", "UT", "UN", "OD",
                                  "OL", "OV", "UC", "UR", "SV", "UV"};
    bool isLong = false;
    for (const char* l : kLong) isLong = isLong || std::strcmp(vr, l) == 0;
    if (isLong) {
      if (at + 12 > n_) return (error_ = truncated(at, 12)), false;
      len = u32(at + 8, big);
      at += 12;
    } else {
      len = u16(at + 6, big);
      at += 8;
    }
    return true;
  }
  // Elements from `at` to `end` (or to an item delimiter when `end` is n_ inside undefined items).
  bool dataset(std::size_t& at, std::size_t end, int depth) {
    if (depth > 16) return (error_ = "sequences nested more than 16 deep"), false;
    while (at < end) {
      const std::size_t start = at;
      if (at + 8 > end) return (error_ = truncated(at, 8)), false;
      const std::uint16_t group = u16(at, big_), element = u16(at + 2, big_);
      std::uint32_t len;
      if (!header(at, explicit_, big_, len)) return false;
      if (group == 0xfffe && element == 0xe00d) return true;  // item delimiter
      if (len == kUndefined) {
        if (!undefinedSequence(at, depth)) return false;
        continue;
      }
      if (len > end - at) return (error_ = truncated(start, len)), false;
      at += len;
    }
    return true;
  }
  // Items until the sequence delimiter; each item is a dataset or (pixel data) raw fragment.
  bool undefinedSequence(std::size_t& at, int depth) {
    while (true) {
      const std::size_t start = at;
      if (at + 8 > n_) return (error_ = truncated(at, 8)), false;
      const std::uint16_t group = u16(at, big_), element = u16(at + 2, big_);
      const std::uint32_t len = u32(at + 4, big_);
      at += 8;
      if (group != 0xfffe)
        return (error_ = fmt::format("corrupt sequence: no item tag at offset {}", start)), false;
      if (element == 0xe0dd) return true;  // sequence delimiter
      if (element != 0xe000)
        return (error_ = fmt::format("corrupt sequence item at offset {}", start)), false;
      if (len == kUndefined) {
        if (!dataset(at, n_, depth + 1)) return false;
        continue;
      }
      if (len > n_ - at) return (error_ = truncated(start, len)), false;
      at += len;
    }
  }

  const unsigned char* d_;
  std::size_t n_;
  bool explicit_ = true, big_ = false;
  std::string error_;
};

// Reads at most maxBytes: a file that grows while it is read (or a device behind a link) cannot
// make it read forever.
void checkStructure(const std::string& file, std::uintmax_t maxBytes) {
  const std::uintmax_t size = fileSizeOrFail(file);
  if (size > maxBytes) fail(file, "file of " + overFileLimit(size, maxBytes));
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) fail(file, "cannot open");
  std::vector<unsigned char> bytes;
  unsigned char buf[1 << 16];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
    if (bytes.size() + n > maxBytes) {
      std::fclose(f);
      fail(file, "file grew while it was read: " + overFileLimit(bytes.size() + n, maxBytes));
    }
    bytes.insert(bytes.end(), buf, buf + n);
  }
  std::fclose(f);
  const std::string why = StructureWalker(bytes.data(), bytes.size()).walk();
  if (!why.empty()) fail(file, why);
}

bool nearlyEqual(const glm::dvec3& a, const glm::dvec3& b, double tol) {
  return glm::length(a - b) <= tol;
}
}  // namespace

namespace {
void quietGdcm() {
  static std::once_flag quiet;
  std::call_once(quiet, [] {
    gdcm::Trace::SetDebug(false);
    gdcm::Trace::SetWarning(false);
    gdcm::Trace::SetError(false);
  });
}
}  // namespace

// GDCM is built with assertions on Debian: a malformed file meta group or element can end in
// abort() inside any GDCM read (the dicom fuzz target finds such files within minutes). The whole
// DICOM load runs in a child process so that such a file is a LoadError, not a dead server.
LoadedVolume loadDicom(const fs::path& path, const LoadOptions& options) {
  quietGdcm();
  return loadInChildProcess(
      path, "DICOM reader", options.memoryBudgetBytes,
      [&] { return loadDicomInProcess(path, options); }, options.progress);
}

LoadedVolume loadDicomInProcess(const fs::path& path, const LoadOptions& options) {
  quietGdcm();
  try {
    // 1. The candidate files.
    std::vector<std::string> files;
    std::error_code ec;
    std::string source = "directory";
    const std::uintmax_t maxFileBytes =
        std::min<std::uintmax_t>(kMaxDicomFileBytes, options.memoryBudgetBytes);
    if (fs::is_directory(path, ec)) {
      for (auto it = fs::recursive_directory_iterator(
               path, fs::directory_options::skip_permission_denied, ec);
           it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (ec) break;
        if (!it->is_regular_file(ec)) continue;
        const std::string name = it->path().filename().string();
        if (name == "DICOMDIR" || (!name.empty() && name[0] == '.')) continue;
        files.push_back(it->path().string());
      }
      if (files.empty()) fail(path, "empty directory: no files to read as DICOM");
    } else {
      checkStructure(path.string(), maxFileBytes);
      bool isDicomdir = path.filename() == "DICOMDIR";
      if (!isDicomdir) {
        gdcm::Reader probe;
        probe.SetFileName(path.string().c_str());
        if (probe.ReadUpToTag(gdcm::Tag(0x0008, 0x0016))) {
          gdcm::MediaStorage ms;
          ms.SetFromFile(probe.GetFile());
          isDicomdir = ms == gdcm::MediaStorage::MediaStorageDirectoryStorage;
        }
      }
      if (isDicomdir) {
        files = filesOfDicomdir(path, maxFileBytes);
        source = "DICOMDIR";
        if (files.empty()) fail(path, "DICOMDIR references no files");
      } else {
        files.push_back(path.string());
        source = "file";
      }
    }
    std::sort(files.begin(), files.end());
    for (const std::string& f : files) checkStructure(f, maxFileBytes);

    // 2. Headers only, grouped by series.
    gdcm::Scanner scanner;
    for (const gdcm::Tag& t :
         {kSeriesUid, kSeriesDescription, kModality, kPosition, kOrientation, kRows, kColumns,
          kFrames, kSliceThickness, kSpacingBetween, kPatientName, kPatientId, kStudyDate,
          kStudyDescription, kStudyUid, kFrameOfReferenceUid})
      scanner.AddTag(t);
    if (!scanner.Scan(files)) fail(path, "GDCM could not scan the files");
    std::map<std::string, std::vector<std::string>> bySeries;
    std::size_t notDicom = 0, notImage = 0;
    std::string firstSkipped;
    for (const std::string& f : files) {
      if (!scanner.IsKey(f.c_str())) {
        ++notDicom;
        if (firstSkipped.empty()) firstSkipped = f;
        continue;
      }
      if (trim(scanner.GetValue(f.c_str(), kRows)).empty()) {
        ++notImage;
        if (firstSkipped.empty()) firstSkipped = f;
        continue;
      }
      bySeries[trim(scanner.GetValue(f.c_str(), kSeriesUid))].push_back(f);
    }
    if (bySeries.empty()) {
      if (source == "file")
        fail(path, notImage
                       ? "DICOM file without an image (no Rows/pixel data: a report, plan or "
                         "other non-image object)"
                       : "not a DICOM file GDCM can read (corrupt, truncated or another format)");
      fail(path, fmt::format("no DICOM image among {} file(s) ({} not DICOM, {} non-image DICOM, "
                             "first: {})",
                             files.size(), notDicom, notImage, firstSkipped));
    }

    LoadedVolume out;
    std::vector<std::string> uids;
    for (const auto& [uid, list] : bySeries) {
      const std::string& f = list.front();
      out.series.push_back(fmt::format("{}: {} ({}, \"{}\", {} file(s))", uids.size(),
                                       uid.empty() ? "(no SeriesInstanceUID)" : uid,
                                       trim(scanner.GetValue(f.c_str(), kModality)),
                                       trim(scanner.GetValue(f.c_str(), kSeriesDescription)),
                                       list.size()));
      uids.push_back(uid);
    }
    if (options.listSeriesOnly) return out;
    std::size_t chosen = 0;
    if (!options.seriesUid.empty()) {
      auto it = std::find(uids.begin(), uids.end(), options.seriesUid);
      if (it == uids.end())
        fail(path, fmt::format("no series with UID {}; found: {}", options.seriesUid,
                               fmt::format("{}", fmt::join(out.series, "; "))));
      chosen = static_cast<std::size_t>(it - uids.begin());
    } else if (options.seriesIndex) {
      if (*options.seriesIndex < 0 || static_cast<std::size_t>(*options.seriesIndex) >= uids.size())
        fail(path,
             fmt::format("series index {} out of range; found {} series: {}", *options.seriesIndex,
                         uids.size(), fmt::format("{}", fmt::join(out.series, "; "))));
      chosen = static_cast<std::size_t>(*options.seriesIndex);
    }
    out.seriesUid = uids[chosen];
    if (uids.size() > 1)
      out.notes.push_back(
          fmt::format("{} series found; loaded series {} ({}); choose another by "
                      "UID or index",
                      uids.size(), chosen, uids[chosen]));
    if (notDicom + notImage > 0)
      out.notes.push_back(
          fmt::format("skipped {} non-DICOM and {} non-image file(s)", notDicom, notImage));
    const std::vector<std::string>& members = bySeries[uids[chosen]];
    // Who and what: from the series' first file (these attributes are the same in every slice of
    // a series; the scanner keeps each file's own values, so nothing is mixed across series).
    {
      const char* f = members.front().c_str();
      auto value = [&](const gdcm::Tag& t) { return trim(scanner.GetValue(f, t)); };
      out.study.modality = value(kModality);
      out.study.patientName = value(kPatientName);
      out.study.patientId = value(kPatientId);
      out.study.studyDate = value(kStudyDate);
      out.study.studyDescription = value(kStudyDescription);
      out.study.seriesDescription = value(kSeriesDescription);
      out.study.studyInstanceUid = value(kStudyUid);
      out.study.seriesInstanceUid = uids[chosen];
      out.study.frameOfReferenceUid = value(kFrameOfReferenceUid);
    }

    // 3. Geometry from the headers, before any pixel is decoded.
    std::vector<double> v;
    std::vector<Slice> slices;
    std::string orientationText;
    glm::dvec3 rowDir{1, 0, 0}, colDir{0, 1, 0};
    bool hasOrientation = false;
    std::int64_t rows = 0, cols = 0, totalFrames = 0;
    for (const std::string& f : members) {
      const std::string o = trim(scanner.GetValue(f.c_str(), kOrientation));
      if (!o.empty()) {
        if (!parseNumbers(o, v, 6)) fail(f, "ImageOrientationPatient is not 6 numbers: " + o);
        const glm::dvec3 r(v[0], v[1], v[2]), c(v[3], v[4], v[5]);
        if (!hasOrientation) {
          rowDir = r;
          colDir = c;
          hasOrientation = true;
          orientationText = o;
        } else if (!nearlyEqual(r, rowDir, 1e-4) || !nearlyEqual(c, colDir, 1e-4)) {
          fail(path, fmt::format("mixed orientations in series {}: {} has "
                                 "ImageOrientationPatient {} but {} has {}",
                                 uids[chosen], members.front(), orientationText, f, o));
        }
      } else if (members.size() > 1) {
        fail(f, "no ImageOrientationPatient: the slices of the series cannot be ordered");
      }
      std::vector<double> n;
      const bool okRows = parseNumbers(trim(scanner.GetValue(f.c_str(), kRows)), n, 1);
      const std::int64_t r = okRows ? static_cast<std::int64_t>(n[0]) : 0;
      const bool okCols = parseNumbers(trim(scanner.GetValue(f.c_str(), kColumns)), n, 1);
      const std::int64_t c = okCols ? static_cast<std::int64_t>(n[0]) : 0;
      if (r <= 0 || c <= 0) fail(f, "Rows/Columns missing or not positive");
      if (rows == 0) {
        rows = r;
        cols = c;
      } else if (r != rows || c != cols)
        fail(path, fmt::format("slices of different sizes: {} is {}x{} but {} is {}x{}",
                               members.front(), cols, rows, f, c, r));
      std::int64_t frames = 1;
      const std::string fr = trim(scanner.GetValue(f.c_str(), kFrames));
      if (!fr.empty() && parseNumbers(fr, n, 1)) frames = static_cast<std::int64_t>(n[0]);
      if (frames < 1) fail(f, "NumberOfFrames is not positive");
      if (frames > 1 && members.size() > 1)
        fail(path, fmt::format("series {} mixes a multi-frame file ({}) with other files",
                               uids[chosen], f));
      totalFrames += frames;
      Slice s;
      s.file = f;
      const std::string p = trim(scanner.GetValue(f.c_str(), kPosition));
      if (!p.empty()) {
        if (!parseNumbers(p, v, 3)) fail(f, "ImagePositionPatient is not 3 numbers: " + p);
        s.position = {v[0], v[1], v[2]};
        s.hasPosition = true;
      } else if (members.size() > 1) {
        fail(f, "no ImagePositionPatient: the slices of the series cannot be ordered");
      }
      slices.push_back(s);
    }
    const std::size_t peak = checkGrid(path, cols, rows, totalFrames, 1, options);
    const glm::dvec3 normal = glm::cross(rowDir, colDir);
    if (glm::length(normal) < 0.5 || std::abs(glm::dot(rowDir, colDir)) > 1e-3)
      fail(path,
           "ImageOrientationPatient rows and columns are not orthonormal: " + orientationText);

    // 4. Order along the normal and check the steps.
    glm::dvec3 step(0.0);
    if (slices.size() > 1) {
      for (Slice& s : slices) s.along = glm::dot(s.position, normal);
      std::sort(slices.begin(), slices.end(),
                [](const Slice& a, const Slice& b) { return a.along < b.along; });
      std::vector<double> gaps;
      for (std::size_t i = 1; i < slices.size(); ++i) {
        const double g = slices[i].along - slices[i - 1].along;
        if (g < 1e-3)
          fail(path, fmt::format("two slices at the same position ({:.3f} mm along the normal): "
                                 "{} and {}",
                                 slices[i].along, slices[i - 1].file, slices[i].file));
        gaps.push_back(g);
      }
      std::vector<double> sorted = gaps;
      std::sort(sorted.begin(), sorted.end());
      const double typical = sorted[sorted.size() / 2];
      // Scanners round positions to 0.01 mm or so: 1 % of the step (at least 0.02 mm) absorbs that.
      const double tol = std::max(0.02, 0.01 * typical);
      for (std::size_t i = 0; i < gaps.size(); ++i) {
        if (std::abs(gaps[i] - typical) <= tol) continue;
        const double ratio = gaps[i] / typical;
        if (ratio > 1.5 && std::abs(ratio - std::round(ratio)) * typical <= tol)
          fail(path, fmt::format("missing slice(s): a gap of {:.3f} mm between {} and {} where the "
                                 "series steps {:.3f} mm ({} slice(s) missing)",
                                 gaps[i], slices[i].file, slices[i + 1].file, typical,
                                 static_cast<int>(std::round(ratio)) - 1));
        fail(path, fmt::format("unequal slice spacing: {:.3f} mm between {} and {} but {:.3f} mm "
                               "elsewhere",
                               gaps[i], slices[i].file, slices[i + 1].file, typical));
      }
      step = (slices.back().position - slices.front().position) /
             static_cast<double>(slices.size() - 1);
      const double tilt =
          glm::degrees(std::acos(std::min(1.0, glm::dot(glm::normalize(step), normal))));
      if (tilt > 0.01)
        out.notes.push_back(
            fmt::format("gantry tilt of {:.2f} degrees: kept as a sheared "
                        "worldFromVoxel (slices at their true positions)",
                        tilt));
    }

    // 5. Decode, slice by slice in order.
    Volume vol;
    vol.voxels.reserve(static_cast<std::size_t>(cols * rows * totalFrames));
    Decoded first;
    bool anyScaled = false;
    for (std::size_t i = 0; i < slices.size(); ++i) {
      Decoded d = decode(slices[i].file, &vol.voxels, options.memoryBudgetBytes);
      reportProgress(options.progress, "decoding DICOM files", i + 1, slices.size());
      if (d.cols != static_cast<unsigned>(cols) || d.rows != static_cast<unsigned>(rows))
        fail(slices[i].file, "decoded image size differs from its header");
      if (i == 0)
        first = d;
      else if (d.type != first.type)
        fail(path,
             fmt::format("slices of different pixel types: {} is {} but {} is {}", slices[0].file,
                         voxelTypeName(first.type), slices[i].file, voxelTypeName(d.type)));
      else if (!nearlyEqual(glm::dvec3(d.spacing.x, d.spacing.y, 0),
                            glm::dvec3(first.spacing.x, first.spacing.y, 0), 1e-4))
        fail(path, fmt::format("slices of different pixel spacing: {} and {}", slices[0].file,
                               slices[i].file));
      anyScaled = anyScaled || d.slope != 1.0 || d.intercept != 0.0;
    }
    if (vol.voxels.size() != static_cast<std::size_t>(cols * rows * totalFrames))
      fail(path, "decoded fewer samples than the headers promise");
    if (!(first.spacing.x > 0.0) || !(first.spacing.y > 0.0))
      fail(path,
           fmt::format("pixel spacing {} x {} is not positive", first.spacing.x, first.spacing.y));
    if (!hasOrientation) {
      rowDir = first.rowDir;
      colDir = first.colDir;
    }
    glm::dmat4 lps(1.0);
    lps[0] = glm::dvec4(rowDir * first.spacing.x, 0.0);
    lps[1] = glm::dvec4(colDir * first.spacing.y, 0.0);
    if (slices.size() > 1) {
      lps[2] = glm::dvec4(step, 0.0);
      lps[3] = glm::dvec4(slices.front().position, 1.0);
    } else {
      double dz = first.spacing.z;
      if (totalFrames == 1) {
        std::vector<double> n;
        const char* f = slices[0].file.c_str();
        if (parseNumbers(trim(scanner.GetValue(f, kSpacingBetween)), n, 1) && n[0] > 0)
          dz = n[0];
        else if (parseNumbers(trim(scanner.GetValue(f, kSliceThickness)), n, 1) && n[0] > 0)
          dz = n[0];
        else {
          dz = 1.0;
          out.notes.push_back("single slice without SliceThickness: 1 mm assumed along the normal");
        }
      }
      if (!(dz > 0.0) || !std::isfinite(dz))
        fail(path, fmt::format("slice spacing {} is not positive", dz));
      lps[2] = glm::dvec4(normal * dz, 0.0);
      lps[3] = glm::dvec4(slices[0].hasPosition ? slices[0].position : first.origin, 1.0);
      if (!slices[0].hasPosition)
        out.notes.push_back("no ImagePositionPatient: origin taken as GDCM reports it");
      if (totalFrames > 1)
        out.notes.push_back(
            fmt::format("multi-frame file: {} frames, {:.3f} mm apart", totalFrames, dz));
    }
    vol.dims =
        glm::ivec3(static_cast<int>(cols), static_cast<int>(rows), static_cast<int>(totalFrames));
    vol.worldFromVoxel = kRasFromLps * lps;
    vol.storedType = first.type;
    vol.updateRange();
    out.notes.push_back(fmt::format("DICOM {} ({} slice file(s)), LPS converted to RAS{}", source,
                                    slices.size(),
                                    anyScaled ? ", RescaleSlope/Intercept applied" : ""));
    out.frames.push_back(std::move(vol));
    out.peakBytes = peak;
    return out;
  } catch (const LoadError&) {
    throw;
  } catch (const std::bad_alloc&) {
    fail(path,
         "out of memory while GDCM read it: a length in the file claims more than the memory "
         "budget allows");
  } catch (const std::exception& e) {
    fail(path, fmt::format("DICOM reader failed: {}", e.what()));
  }
}

}  // namespace lensroom::io
