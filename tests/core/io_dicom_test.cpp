// DICOM loading. Facts of Debian's python3-pydicom test files were read with pydicom itself
// (/usr/bin/python3: dcmread, Rows, Columns, ImagePositionPatient, PixelSpacing, Rescale*, and
// struct.unpack of PixelData for min/max/sum). Series with known geometry faults are written here
// byte by byte (explicit VR little endian) by tests/core/io_test_writers.h.
#include <gtest/gtest.h>

#include "renderer/core/io/detail.h"
#include "renderer/core/io/load.h"
#include "tests/core/io_test_writers.h"
#include "tests/core/io_util.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {
const fs::path kPydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files";

bool havePydicom() {
  if (fs::exists(kPydicom)) return true;
  if (test::inCi()) ADD_FAILURE() << kPydicom << " missing under CI (python3-pydicom)";
  return false;
}

glm::dvec3 world(const Volume& v, double i, double j, double k) {
  return glm::dvec3(v.worldFromVoxel * glm::dvec4(i, j, k, 1.0));
}

void expectNear(const glm::dvec3& a, const glm::dvec3& b, double tol) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

using lensroom::test::errorOf;

// A series of n slices along z with the given positions; pixel value = 1000 + 10 * slice + index.
fs::path writeSeries(const fs::path& dir, const std::vector<std::string>& positions,
                     const std::vector<std::string>& orientations = {}) {
  fs::create_directories(dir);
  for (std::size_t s = 0; s < positions.size(); ++s) {
    test::DicomSlice d;
    d.position = positions[s];
    if (!orientations.empty()) d.orientation = orientations[s];
    for (int p = 0; p < 12; ++p) d.pixels.push_back(static_cast<std::int16_t>(1000 + 10 * s + p));
    // Files named in reverse order: the loader must order by position, not name.
    test::writeBytes(dir / ("slice" + std::to_string(positions.size() - s)),
                     test::dicom(d, static_cast<int>(s) + 1));
  }
  return dir;
}
}  // namespace

TEST(DicomPydicom, CtSeriesOfFiveSlices) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  const LoadedVolume lv = loadVolume(kPydicom / "dicomdirtests/98892001/CT5N");
  const Volume& v = lv.frames[0];
  EXPECT_EQ(lv.format, "dicom");
  EXPECT_EQ(v.dims, glm::ivec3(16, 16, 5));
  EXPECT_EQ(v.storedType, VoxelType::Int16);
  // pydicom: PixelSpacing 0.488281, IPP z from -1.2375 to 8.7625 in 2.5 mm steps, x -72.199997,
  // y -143 (LPS), IOP identity; RAS negates x and y. DS strings hold 6 decimals: 1e-6 tolerance.
  expectNear(v.spacing(), {0.488281, 0.488281, 2.5}, 1e-6);
  expectNear(world(v, 0, 0, 0), {72.199997, 143.0, -1.2375}, 1e-6);
  expectNear(world(v, 15, 15, 4), {72.199997 - 15 * 0.488281, 143.0 - 15 * 0.488281, 8.7625}, 1e-5);
  EXPECT_EQ(orientationCode(v.worldFromVoxel), "LPS");
  // Stored 136..1109 over the five slices, RescaleSlope 1, RescaleIntercept -1024 -> HU.
  EXPECT_EQ(v.minValue, 136.0f - 1024.0f);
  EXPECT_EQ(v.maxValue, 1109.0f - 1024.0f);
  EXPECT_EQ(lv.series.size(), 1u);
  // The study attributes, read with pydicom from every slice of CT5N (the same in all five):
  // Modality, PatientName, PatientID, StudyDate, StudyDescription (present, empty),
  // SeriesDescription, StudyInstanceUID, SeriesInstanceUID, FrameOfReferenceUID.
  StudyInfo want;
  want.modality = "CT";
  want.patientName = "Doe^Peter";
  want.patientId = "98890234";
  want.studyDate = "20010101";
  want.studyDescription = "";
  want.seriesDescription = "SmartScore - Gated 0.5 sec";
  want.studyInstanceUid = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.1";
  want.seriesInstanceUid = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
  want.frameOfReferenceUid = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.4";
  EXPECT_EQ(lv.study, want);
  EXPECT_EQ(lv.seriesUid, want.seriesInstanceUid);
}

// The study attributes come from the series chosen, not from whichever file was read first.
TEST(DicomWritten, StudyInfoIsTheChosenSeries) {
  const fs::path dir = test::scratchDir("dicom-study-info");
  writeSeries(dir / "a", {"0\\0\\0", "0\\0\\1"});
  test::DicomSlice other;
  other.seriesUid = "1.2.826.0.1.3680043.2.1125.2";
  other.pixels.assign(12, 7);
  test::writeBytes(dir / "b", test::dicom(other, 1));
  LoadOptions o;
  o.seriesUid = other.seriesUid;
  const LoadedVolume lv = loadVolume(dir, o);
  // What tests/core/io_test_writers.h writes: Modality CT, its fixed study UID, no patient.
  EXPECT_EQ(lv.study.modality, "CT");
  EXPECT_EQ(lv.study.studyInstanceUid, "1.2.826.0.1.3680043.2.1125.7");
  EXPECT_EQ(lv.study.seriesInstanceUid, other.seriesUid);
  EXPECT_EQ(lv.study.patientName, "");
  o.seriesUid = "1.2.826.0.1.3680043.2.1125.1";
  EXPECT_EQ(loadVolume(dir, o).study.seriesInstanceUid, o.seriesUid);
  fs::remove_all(dir);
}

TEST(DicomPydicom, SingleCtSliceInHounsfieldUnits) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  const Volume v = loadVolume(kPydicom / "CT_small.dcm").frames[0];
  EXPECT_EQ(v.dims, glm::ivec3(128, 128, 1));
  // pydicom: stored 128..2191, intercept -1024; PixelSpacing 0.661468; SliceThickness 5;
  // IPP (-158.135803, -179.035797, -75.699997) LPS.
  EXPECT_EQ(v.minValue, 128.0f - 1024.0f);
  EXPECT_EQ(v.maxValue, 2191.0f - 1024.0f);
  expectNear(v.spacing(), {0.661468, 0.661468, 5.0}, 1e-6);
  expectNear(world(v, 0, 0, 0), {158.135803, 179.035797, -75.699997}, 1e-6);
}

TEST(DicomPydicom, EveryLosslessTransferSyntaxDecodesToTheSameVoxels) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  const Volume ref = loadVolume(kPydicom / "MR_small.dcm").frames[0];
  // pydicom on the uncompressed file: 64x64, min 127, max 2145, sum 2125338.
  EXPECT_EQ(ref.dims, glm::ivec3(64, 64, 1));
  double sum = 0;
  for (float x : ref.voxels) sum += x;
  EXPECT_EQ(sum, 2125338.0);
  EXPECT_EQ(ref.minValue, 127.0f);
  EXPECT_EQ(ref.maxValue, 2145.0f);
  for (const char* name :
       {"MR_small_RLE.dcm", "MR_small_jp2klossless.dcm", "MR_small_jpeg_ls_lossless.dcm",
        "MR_small_bigendian.dcm", "MR_small_implicit.dcm", "MR_small_expb.dcm"}) {
    SCOPED_TRACE(name);
    const Volume v = loadVolume(kPydicom / name).frames[0];
    ASSERT_EQ(v.dims, ref.dims);
    EXPECT_EQ(v.voxels, ref.voxels);
    EXPECT_EQ(v.worldFromVoxel, ref.worldFromVoxel);
  }
}

TEST(DicomPydicom, LossyAndMultiFrameFiles) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  // 12-bit JPEG extended (lossy, 1.2.840.10008.1.2.4.51) decodes; pydicom: Rows 1024, Columns 256.
  EXPECT_EQ(loadVolume(kPydicom / "JPEG-lossy.dcm").frames[0].dims, glm::ivec3(256, 1024, 1));
  const fs::path gdcmExample = "/usr/share/doc/libgdcm3.0/examples/00191113.dcm";
  if (fs::exists(gdcmExample)) {
    const LoadedVolume lv = loadVolume(gdcmExample);
    EXPECT_EQ(lv.frames[0].dims, glm::ivec3(512, 512, 4));
  }
  // Colour and non-image objects are refused by name.
  EXPECT_NE(errorOf(kPydicom / "SC_rgb_rle.dcm").find("colour"), std::string::npos);
  EXPECT_NE(errorOf(kPydicom / "rtplan.dcm").find("without an image"), std::string::npos);
}

TEST(DicomPydicom, DicomdirListsSeriesAndChoosesByIndexOrUid) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  const fs::path dicomdir = kPydicom / "dicomdirtests/DICOMDIR";
  LoadOptions list;
  list.listSeriesOnly = true;
  const LoadedVolume listed = loadVolume(dicomdir, list);
  EXPECT_TRUE(listed.frames.empty());
  ASSERT_GT(listed.series.size(), 1u) << "the DICOMDIR references several series";
  // The CT5N series' SeriesInstanceUID, read with pydicom from its slices.
  const std::string ct5n = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
  std::size_t index = listed.series.size();
  for (std::size_t i = 0; i < listed.series.size(); ++i)
    if (listed.series[i].find(ct5n) != std::string::npos) index = i;
  ASSERT_LT(index, listed.series.size());
  LoadOptions byUid;
  byUid.seriesUid = ct5n;
  const LoadedVolume a = loadVolume(dicomdir, byUid);
  EXPECT_EQ(a.frames[0].dims, glm::ivec3(16, 16, 5));
  LoadOptions byIndex;
  byIndex.seriesIndex = static_cast<int>(index);
  const LoadedVolume b = loadVolume(dicomdir, byIndex);
  EXPECT_EQ(b.seriesUid, ct5n);
  EXPECT_EQ(b.frames[0].voxels, a.frames[0].voxels);
  // CT2N (series ...16302.0.2) mixes a localizer orientation with axial slices: refused, named.
  LoadOptions mixed;
  mixed.seriesUid = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.2";
  EXPECT_NE(errorOf(dicomdir, mixed).find("mixed orientations"), std::string::npos);
  byUid.seriesUid = "1.2.3.4.5.no.such";
  EXPECT_NE(errorOf(dicomdir, byUid).find("no series with UID"), std::string::npos);
  byIndex.seriesIndex = 99;
  EXPECT_NE(errorOf(dicomdir, byIndex).find("out of range"), std::string::npos);
}

TEST(DicomWritten, SlicesOrderedByPositionNotName) {
  const fs::path dir = test::scratchDir("dicom-order");
  writeSeries(dir / "s", {"10\\20\\-5", "10\\20\\-3", "10\\20\\-1"});
  const LoadedVolume lv = loadVolume(dir / "s");
  const Volume& v = lv.frames[0];
  EXPECT_EQ(v.dims, glm::ivec3(3, 4, 3));
  // Slice s holds 1000 + 10 s + p; intercept -1024.
  EXPECT_EQ(v.at(0, 0, 0), 1000.0f - 1024.0f);
  EXPECT_EQ(v.at(2, 3, 2), 1000.0f + 20 + 11 - 1024.0f);
  expectNear(world(v, 0, 0, 0), {-10, -20, -5}, 1e-9);
  expectNear(v.spacing(), {0.5, 0.5, 2.0}, 1e-9);
  fs::remove_all(dir);
}

TEST(DicomWritten, GantryTiltKeptAsShear) {
  const fs::path dir = test::scratchDir("dicom-tilt");
  // Each slice 2 mm along z and 0.5 mm along y (LPS): a tilt of atan(0.5 / 2) = 14.04 degrees.
  writeSeries(dir / "s", {"0\\0\\0", "0\\0.5\\2", "0\\1\\4", "0\\1.5\\6"});
  const LoadedVolume lv = loadVolume(dir / "s");
  const Volume& v = lv.frames[0];
  expectNear(world(v, 0, 0, 3), {0, -1.5, 6}, 1e-9);  // the last slice at its true position
  bool noted = false;
  for (const auto& n : lv.notes)
    noted = noted || n.find("gantry tilt of 14.04") != std::string::npos;
  EXPECT_TRUE(noted);
  fs::remove_all(dir);
}

TEST(DicomWritten, GeometryFaultsRefusedSayingWhich) {
  const fs::path dir = test::scratchDir("dicom-faults");
  EXPECT_NE(errorOf(writeSeries(dir / "missing", {"0\\0\\0", "0\\0\\2", "0\\0\\6", "0\\0\\8"}))
                .find("missing slice"),
            std::string::npos);
  EXPECT_NE(errorOf(writeSeries(dir / "unequal", {"0\\0\\0", "0\\0\\2", "0\\0\\5", "0\\0\\7"}))
                .find("unequal slice spacing"),
            std::string::npos);
  EXPECT_NE(
      errorOf(writeSeries(dir / "dup", {"0\\0\\0", "0\\0\\2", "0\\0\\2"})).find("same position"),
      std::string::npos);
  EXPECT_NE(errorOf(writeSeries(dir / "mixed", {"0\\0\\0", "0\\0\\2"},
                                {"1\\0\\0\\0\\1\\0", "1\\0\\0\\0\\0\\-1"}))
                .find("mixed orientations"),
            std::string::npos);
  fs::create_directories(dir / "empty");
  EXPECT_NE(errorOf(dir / "empty").find("empty directory"), std::string::npos);
  // A non-image DICOM (an SR-like object without image attributes) and a text file.
  fs::create_directories(dir / "nonimage");
  test::DicomSlice sr;
  sr.image = false;
  test::writeBytes(dir / "nonimage" / "report", test::dicom(sr, 1));
  test::writeBytes(dir / "nonimage" / "notes.txt", {'h', 'i'});
  const std::string e = errorOf(dir / "nonimage");
  EXPECT_NE(e.find("no DICOM image"), std::string::npos) << e;
  // Header lie: Rows 400 with 24 bytes of pixels.
  test::DicomSlice lie;
  lie.rows = 400;
  lie.pixels.assign(12, 5);
  test::writeBytes(dir / "lie.dcm", test::dicom(lie, 1));
  const std::string l = errorOf(dir / "lie.dcm");
  EXPECT_NE(l.find((dir / "lie.dcm").string()), std::string::npos) << l;
  // Budget: 3x4x2 voxels = 96 bytes against 64.
  LoadOptions small;
  small.memoryBudgetBytes = 64;
  EXPECT_NE(
      errorOf(writeSeries(dir / "budget", {"0\\0\\0", "0\\0\\2"}), small).find("memory budget"),
      std::string::npos);
  fs::remove_all(dir);
}

// pydicom's DICOMDIR copied with one ReferencedFileID (77654033\CR1\6154, 18 bytes) rewritten in
// place to an ID of the same padded length: an absolute path, "..", a link out and a folder must
// each be refused naming the entry, before any of them is read.
TEST(DicomPydicom, DicomdirEntriesMustStayInsideItsFolder) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  const fs::path root = test::scratchDir("dicomdir-escape");
  const fs::path dd = root / "dd";
  fs::copy(kPydicom / "dicomdirtests", dd, fs::copy_options::recursive);
  fs::copy_file(kPydicom / "CT_small.dcm", root / "outside.dcm");
  fs::create_symlink(root / "outside.dcm", dd / "LINK");
  const std::vector<unsigned char> original = test::readBytes(dd / "DICOMDIR");
  const std::string entry = "77654033\\CR1\\6154 ";
  const std::string text(original.begin(), original.end());
  const std::size_t at = text.find(entry);
  ASSERT_NE(at, std::string::npos);
  LoadOptions ct5n;
  ct5n.seriesUid = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
  // The unchanged copy loads: the check accepts every real entry.
  EXPECT_EQ(loadVolume(dd / "DICOMDIR", ct5n).frames.at(0).dims, glm::ivec3(16, 16, 5));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"/dev/zero", "is an absolute path"},
      {"..\\outside.dcm", "outside the DICOMDIR's folder"},
      {"../outside.dcm", "outside the DICOMDIR's folder"},
      {"LINK", "outside the DICOMDIR's folder"},
      {"77654033\\CR1", "not a regular file"},
  };
  for (const auto& [id, why] : cases) {
    SCOPED_TRACE(id);
    std::vector<unsigned char> bytes = original;
    std::string padded = id;
    padded.resize(entry.size(), ' ');
    std::copy(padded.begin(), padded.end(), bytes.begin() + static_cast<std::ptrdiff_t>(at));
    test::writeBytes(dd / "DICOMDIR", bytes);
    const std::string e = errorOf(dd / "DICOMDIR", ct5n);
    EXPECT_NE(e.find("ReferencedFileID '" + id + "' "), std::string::npos) << e;
    EXPECT_NE(e.find(why), std::string::npos) << e;
  }
  fs::remove_all(root);
}

// GDCM (as Debian builds it) ends some malformed files in abort(); the DICOM load runs in a child
// process, so such a file is a LoadError and this process goes on loading.
TEST(DicomIsolated, AnAbortInsideGdcmIsALoadErrorAndTheProcessGoesOn) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  const fs::path bad = test::sourceDir() / "tests/fuzz/regressions/dicom/gdcm-file-meta-assert.dcm";
  ASSERT_TRUE(fs::exists(bad));
  // Read in this process, the file aborts it: the isolation is what the error below rests on.
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(io::loadDicomInProcess(bad, {}), "");
  const std::string e = errorOf(bad);
  EXPECT_NE(e.find("the DICOM reader stopped on signal 6"), std::string::npos) << e;
  EXPECT_NE(e.find(bad.string()), std::string::npos) << e;
  EXPECT_EQ(loadVolume(kPydicom / "CT_small.dcm").frames.at(0).dims, glm::ivec3(128, 128, 1));
}

TEST(DicomIsolated, TheChildHandsBackExactlyWhatTheReaderLoaded) {
  if (!havePydicom()) LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  LoadOptions ct5n;
  ct5n.seriesUid = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";
  for (const auto& [p, o] : std::vector<std::pair<fs::path, LoadOptions>>{
           {kPydicom / "MR_small.dcm", {}}, {kPydicom / "dicomdirtests/DICOMDIR", ct5n}}) {
    SCOPED_TRACE(p);
    const LoadedVolume here = io::loadDicomInProcess(p, o);
    const LoadedVolume there = loadVolume(p, o);
    ASSERT_EQ(there.frames.size(), here.frames.size());
    for (std::size_t f = 0; f < here.frames.size(); ++f) {
      const Volume &a = here.frames[f], &b = there.frames[f];
      EXPECT_EQ(b.dims, a.dims);
      EXPECT_EQ(b.worldFromVoxel, a.worldFromVoxel);
      EXPECT_EQ(b.voxels, a.voxels);
      EXPECT_EQ(b.storedType, a.storedType);
      EXPECT_EQ(b.minValue, a.minValue);
      EXPECT_EQ(b.maxValue, a.maxValue);
    }
    EXPECT_EQ(there.notes, here.notes);
    EXPECT_EQ(there.series, here.series);
    EXPECT_EQ(there.seriesUid, here.seriesUid);
    EXPECT_EQ(there.peakBytes, here.peakBytes);
    EXPECT_EQ(there.study, here.study);
    EXPECT_FALSE(there.study.seriesInstanceUid.empty());
  }
  // Errors keep their type and figures across the process boundary.
  LoadOptions tiny;
  tiny.memoryBudgetBytes = 50000;  // over the 39 KB file, under its 64 KiB of float samples
  try {
    loadVolume(kPydicom / "CT_small.dcm", tiny);
    ADD_FAILURE() << "loaded over budget";
  } catch (const BudgetError& e) {
    EXPECT_EQ(e.budget, 50000u);
    EXPECT_GE(e.needed, 128u * 128u * sizeof(float));
  }
  EXPECT_NE(errorOf(kPydicom / "rtplan.dcm").find("without an image"), std::string::npos);
}

// GDCM sizes a value to the length its element claims before reading it: a 72-byte file claiming
// 3.5 GB. The child process may allocate only what this process holds plus the budget and a
// margin, so the load fails at once instead of taking the machine's memory.
TEST(DicomIsolated, ALengthClaimingGigabytesFailsInsideTheBudget) {
  const fs::path bad =
      test::sourceDir() / "tests/fuzz/regressions/dicom/gdcm-allocates-claimed-length-oom.dcm";
  ASSERT_TRUE(fs::exists(bad));
  LoadOptions o;
  o.memoryBudgetBytes = std::size_t{64} << 20;
  const std::string e = errorOf(bad, o);
  EXPECT_NE(e.find(bad.string()), std::string::npos) << e;
  EXPECT_EQ(e.find("(loaded)"), std::string::npos) << e;
}

// A long series says how far its decoding is (LoadOptions::progress; the server logs it and shows
// it in /readyz): from the child process, ending with the whole count.
TEST(DicomWritten, ProgressLinesCountTheDecodedFiles) {
  std::vector<std::string> positions;
  for (int s = 0; s < 12; ++s) positions.push_back("0\\0\\" + std::to_string(s));
  const fs::path dir = writeSeries(test::scratchDir("dicom-progress"), positions);
  std::vector<std::string> lines;
  LoadOptions o;
  o.progress = [&](const std::string& l) { lines.push_back(l); };
  const LoadedVolume lv = loadVolume(dir, o);
  EXPECT_EQ(lv.frames.at(0).dims.z, 12);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back(), "decoding DICOM files: 12 of 12 (100 %)");
  EXPECT_LE(lines.size(), 3u);  // about one a second, and the last
}
