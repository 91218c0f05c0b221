// NIfTI loading checked against facts read independently: header fields and voxel values taken
// with Python's struct module from the files themselves (/usr/bin/python3, gzip + struct.unpack
// at the NIfTI-1 offsets: dim @40, datatype @70, pixdim @76, scl_slope @112, srow @280), and files
// written byte by byte here from the NIfTI-1/-2 header layouts.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "renderer/core/io/load.h"
#include "tests/core/io_test_writers.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {
const fs::path kTemplates = "/usr/share/mricron/templates";

fs::path debianFile(const fs::path& p) {
  if (!fs::exists(p)) {
    if (test::inCi()) ADD_FAILURE() << p << " missing under CI (deploy/packages.txt installs it)";
    return {};
  }
  return p;
}

glm::dvec3 world(const Volume& v, double i, double j, double k) {
  return glm::dvec3(v.worldFromVoxel * glm::dvec4(i, j, k, 1.0));
}

std::vector<unsigned char> int16Data(const std::vector<std::int16_t>& v, bool big = false) {
  test::Bytes b(0, big);
  for (auto x : v) b.append(x);
  return b.b;
}
}  // namespace

TEST(NiftiColin27, DimsWorldAndRangeMatchTheHeader) {
  const fs::path p = debianFile(kTemplates / "ch2.nii.gz");
  if (p.empty()) LENSROOM_SKIP_OR_FAIL_IN_CI("mricron-data not installed");
  const LoadedVolume lv = loadVolume(p);
  ASSERT_EQ(lv.frames.size(), 1u);
  const Volume& v = lv.frames[0];
  EXPECT_EQ(lv.format, "nifti");
  EXPECT_EQ(v.dims, glm::ivec3(181, 217, 181));  // dim[1..3]
  EXPECT_EQ(v.storedType, VoxelType::UInt8);     // datatype 2
  // sform_code 4, srow_x/y/z = (1 0 0 -90) (0 1 0 -125) (0 0 1 -71): exact in double.
  EXPECT_EQ(world(v, 0, 0, 0), glm::dvec3(-90, -125, -71));
  EXPECT_EQ(world(v, 180, 216, 180), glm::dvec3(90, 91, 109));
  EXPECT_EQ(v.spacing(), glm::dvec3(1.0));
  EXPECT_EQ(orientationCode(v.worldFromVoxel), "RAS");
  // min 0, max 254, sum 317151210 (struct over all 7.1 M bytes); integers are exact in float.
  EXPECT_EQ(v.minValue, 0.0f);
  EXPECT_EQ(v.maxValue, 254.0f);
  double sum = 0;
  for (float x : v.voxels) sum += x;
  EXPECT_EQ(sum, 317151210.0);
}

TEST(NiftiColin27, BrainAndLabelsShareTheHeadGrid) {
  const fs::path head = debianFile(kTemplates / "ch2.nii.gz");
  if (head.empty()) LENSROOM_SKIP_OR_FAIL_IN_CI("mricron-data not installed");
  const Volume h = loadVolume(head).frames[0];
  const Volume brain = loadVolume(kTemplates / "ch2bet.nii.gz").frames[0];
  const Volume labels = loadVolume(kTemplates / "brodmann.nii.gz").frames[0];
  EXPECT_EQ(brain.dims, h.dims);
  EXPECT_EQ(labels.dims, h.dims);
  EXPECT_EQ(brain.worldFromVoxel, h.worldFromVoxel);
  // brodmann has sform_code 4 and qform_code 0: the sform rule gives the same matrix.
  EXPECT_EQ(labels.worldFromVoxel, h.worldFromVoxel);
  EXPECT_EQ(labels.maxValue, 48.0f);  // struct: max label 48
}

TEST(NiftiShared, BigEndianInt16) {
  LENSROOM_SHARED_DATA_OR_SKIP(p, "tiny/nibabel_anatomical.nii");
  const LoadedVolume lv = loadVolume(p);
  const Volume& v = lv.frames[0];
  EXPECT_EQ(v.dims, glm::ivec3(33, 41, 25));
  EXPECT_EQ(v.storedType, VoxelType::Int16);
  // struct with '>' (sizeof_hdr reads 348 only big-endian): min -610, max 30393, v(3,5,2) 10098,
  // v(10,20,12) 10872; srow (-2 0 0 32) (0 2 0 -40) (0 0 2 -16), sform_code 2.
  EXPECT_EQ(v.minValue, -610.0f);
  EXPECT_EQ(v.maxValue, 30393.0f);
  EXPECT_EQ(v.at(3, 5, 2), 10098.0f);
  EXPECT_EQ(v.at(10, 20, 12), 10872.0f);
  EXPECT_EQ(world(v, 0, 0, 0), glm::dvec3(32, -40, -16));
  EXPECT_EQ(world(v, 1, 1, 1), glm::dvec3(30, -38, -14));
  EXPECT_EQ(orientationCode(v.worldFromVoxel), "LAS");
}

TEST(NiftiShared, FourDimensionalLoadsOneChosenVolumeAndSaysSo) {
  LENSROOM_SHARED_DATA_OR_SKIP(p, "tiny/nibabel_functional.nii");
  // dim 17x21x3x20, int16, scl_slope 0.07540696859359741, scl_inter 3100.76171875 (struct).
  const double slope = 0.07540696859359741, inter = 3100.76171875;
  const LoadedVolume first = loadVolume(p);
  ASSERT_EQ(first.frames.size(), 1u);
  EXPECT_EQ(first.frames[0].dims, glm::ivec3(17, 21, 3));
  bool said = false;
  for (const auto& n : first.notes)
    said = said || n.find("loaded volume 0 of 20") != std::string::npos;
  EXPECT_TRUE(said);
  // Stored v(8,10,1) is 10145 in volume 0 and 10743 in volume 19; float holds ~7 digits of the
  // ~3800-valued result, so 1e-3 absolute covers the float rounding.
  EXPECT_NEAR(first.frames[0].at(8, 10, 1), 10145 * slope + inter, 1e-3);
  LoadOptions o;
  o.frame = 19;
  EXPECT_NEAR(loadVolume(p, o).frames[0].at(8, 10, 1), 10743 * slope + inter, 1e-3);
  o.allFrames = true;
  const LoadedVolume all = loadVolume(p, o);
  ASSERT_EQ(all.frames.size(), 20u);
  EXPECT_NEAR(all.frames[19].at(8, 10, 1), 10743 * slope + inter, 1e-3);
  o.allFrames = false;
  o.frame = 20;
  EXPECT_THROW(loadVolume(p, o), LoadError);
}

TEST(NiftiShared, ScaledUint8CtTemplate) {
  LENSROOM_SHARED_DATA_OR_SKIP(p, "mni/scct.nii");
  const Volume v = loadVolume(p).frames[0];
  // scl_slope 14.880134582519531, inter 0; stored v(10,20,12) = 18, max 255 (struct).
  EXPECT_NEAR(v.at(10, 20, 12), 18 * 14.880134582519531, 1e-3);  // float rounding of ~268
  EXPECT_NEAR(v.maxValue, 255 * 14.880134582519531, 1e-3);
  EXPECT_EQ(v.storedType, VoxelType::UInt8);
}

TEST(NiftiWritten, EveryDatatypeInBothByteOrders) {
  const fs::path dir = test::scratchDir("nifti-types");
  struct Case {
    short code, bitpix;
    VoxelType type;
  };
  const Case cases[] = {{2, 8, VoxelType::UInt8},    {256, 8, VoxelType::Int8},
                        {4, 16, VoxelType::Int16},   {512, 16, VoxelType::UInt16},
                        {8, 32, VoxelType::Int32},   {16, 32, VoxelType::Float32},
                        {64, 64, VoxelType::Float64}};
  for (bool big : {false, true}) {
    for (const Case& c : cases) {
      test::Nifti1Spec s;
      s.datatype = c.code;
      s.bitpix = c.bitpix;
      s.bigEndian = big;
      s.pixdim[0] = 1.5f;
      test::Bytes data(0, big);
      // 24 samples: value(n) = n - 3 for signed types (so negatives appear), n otherwise.
      const bool isSigned = c.type == VoxelType::Int8 || c.type == VoxelType::Int16 ||
                            c.type == VoxelType::Int32 || c.type == VoxelType::Float32 ||
                            c.type == VoxelType::Float64;
      for (int n = 0; n < 24; ++n) {
        const int x = isSigned ? n - 3 : n;
        switch (c.type) {
          case VoxelType::UInt8:
            data.append(static_cast<std::uint8_t>(x));
            break;
          case VoxelType::Int8:
            data.append(static_cast<std::int8_t>(x));
            break;
          case VoxelType::Int16:
            data.append(static_cast<std::int16_t>(x));
            break;
          case VoxelType::UInt16:
            data.append(static_cast<std::uint16_t>(x));
            break;
          case VoxelType::Int32:
            data.append(static_cast<std::int32_t>(x));
            break;
          case VoxelType::Float32:
            data.append(static_cast<float>(x) + 0.25f);
            break;
          case VoxelType::Float64:
            data.append(static_cast<double>(x) + 0.25);
            break;
          default:
            break;
        }
      }
      // Appended piece by piece: GCC 12 reads "t" + std::string(...) as an overlapping memcpy
      // (-Wrestrict).
      std::string name = "t";
      name += std::to_string(c.code);
      name += big ? "be.nii" : "le.nii";
      const fs::path p = dir / name;
      test::writeBytes(p, test::nifti1(s, data.b));
      SCOPED_TRACE(p.string());
      const Volume v = loadVolume(p).frames[0];
      EXPECT_EQ(v.storedType, c.type);
      EXPECT_EQ(v.dims, glm::ivec3(2, 3, 4));
      const float frac =
          (c.type == VoxelType::Float32 || c.type == VoxelType::Float64) ? 0.25f : 0.0f;
      for (int n = 0; n < 24; ++n)
        EXPECT_EQ(v.voxels[static_cast<std::size_t>(n)],
                  static_cast<float>(isSigned ? n - 3 : n) + frac);
    }
  }
}

TEST(NiftiWritten, QformUsedWhenNoSformAndSformPreferred) {
  const fs::path dir = test::scratchDir("nifti-forms");
  test::Nifti1Spec s;
  s.pixdim[0] = 2;
  s.pixdim[1] = 3;
  s.pixdim[2] = 4;
  s.qformCode = 1;
  // Quaternion (b, c, d) = (0, 0, sin 45deg): a 90 degree turn about z, R =
  // [[0,-1,0],[1,0,0],[0,0,1]]; qform = R * diag(pixdim) + offset (NIfTI-1 method 2).
  s.quatern[2] = static_cast<float>(std::sqrt(0.5));
  s.quatern[3] = 10;
  s.quatern[4] = 20;
  s.quatern[5] = 30;
  const auto data = int16Data(std::vector<std::int16_t>(24, 7));
  test::writeBytes(dir / "q.nii", test::nifti1(s, data));
  const Volume q = loadVolume(dir / "q.nii").frames[0];
  // float quaternion: sqrt(0.5) rounded to float leaves ~1e-7 relative error in R.
  const glm::dvec3 p = world(q, 1, 1, 1);
  EXPECT_NEAR(p.x, 10 - 3, 1e-5);
  EXPECT_NEAR(p.y, 20 + 2, 1e-5);
  EXPECT_NEAR(p.z, 30 + 4, 1e-5);
  // Same file plus an sform: the sform wins.
  s.sformCode = 2;
  const float srow[12] = {-1, 0, 0, 5, 0, 1, 0, 6, 0, 0, 1, 7};
  std::copy(srow, srow + 12, s.srow);
  test::writeBytes(dir / "s.nii", test::nifti1(s, data));
  const Volume sv = loadVolume(dir / "s.nii").frames[0];
  EXPECT_EQ(world(sv, 1, 1, 1), glm::dvec3(4, 7, 8));
  // Neither: diag(pixdim), origin at voxel 0 (ANALYZE method 1).
  s.sformCode = 0;
  s.qformCode = 0;
  test::writeBytes(dir / "none.nii", test::nifti1(s, data));
  EXPECT_EQ(world(loadVolume(dir / "none.nii").frames[0], 1, 1, 1), glm::dvec3(2, 3, 4));
  fs::remove_all(dir);
}

TEST(NiftiWritten, NiftiTwo) {
  const fs::path dir = test::scratchDir("nifti2");
  const std::int64_t dims[3] = {3, 2, 2};
  const double srow[12] = {0.5, 0, 0, -1, 0, 0.25, 0, -2, 0, 0, 2, -3};
  std::vector<std::int16_t> values;
  for (int n = 0; n < 12; ++n) values.push_back(static_cast<std::int16_t>(100 * n - 300));
  test::writeBytes(dir / "two.nii", test::nifti2(dims, 4, 16, srow, int16Data(values)));
  const LoadedVolume lv = loadVolume(dir / "two.nii");
  const Volume& v = lv.frames[0];
  EXPECT_EQ(v.dims, glm::ivec3(3, 2, 2));
  EXPECT_EQ(v.at(2, 1, 1), 100.0f * 11 - 300);
  EXPECT_EQ(world(v, 2, 1, 1), glm::dvec3(0, -1.75, -1));
  EXPECT_NE(lv.notes.front().find("NIfTI-2"), std::string::npos);
  fs::remove_all(dir);
}

TEST(NiftiBadInput, RefusedWithTheFileNamed) {
  const fs::path dir = test::scratchDir("nifti-bad");
  auto expectError = [](const fs::path& p, const std::string& what, const LoadOptions& o = {}) {
    try {
      loadVolume(p, o);
      ADD_FAILURE() << p << " loaded; expected an error about " << what;
    } catch (const LoadError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(p.string()), std::string::npos) << m;
      EXPECT_NE(m.find(what), std::string::npos) << m;
    }
  };
  const auto data = int16Data(std::vector<std::int16_t>(24, 1));
  test::Nifti1Spec s;
  s.qformCode = 1;
  int caseNo = 0;
  for (float bad : {0.0f, -1.0f, std::nanf("")}) {
    s.pixdim[1] = bad;
    const fs::path p = dir / ("spacing" + std::to_string(caseNo++) + ".nii");
    test::writeBytes(p, test::nifti1(s, data));
    expectError(p, "pixdim[2]");
  }
  s.pixdim[1] = 1;
  // Header lies: 100^3 voxels promised, 48 bytes present.
  test::Nifti1Spec lie = s;
  lie.dims[0] = lie.dims[1] = lie.dims[2] = 100;
  test::writeBytes(dir / "lie.nii", test::nifti1(lie, data));
  expectError(dir / "lie.nii", "header promises");
  // Memory budget: 24 voxels = 96 bytes as float against a 64-byte budget.
  test::writeBytes(dir / "ok.nii", test::nifti1(s, data));
  LoadOptions small;
  small.memoryBudgetBytes = 64;
  expectError(dir / "ok.nii", "memory budget", small);
  // Singular sform.
  test::Nifti1Spec sing = s;
  sing.sformCode = 1;
  const float srow[12] = {1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0};
  std::copy(srow, srow + 12, sing.srow);
  test::writeBytes(dir / "singular.nii", test::nifti1(sing, data));
  expectError(dir / "singular.nii", "singular");
  // Not NIfTI at all, an unknown extension, a missing file.
  test::writeBytes(dir / "text.nii", {'h', 'e', 'l', 'l', 'o'});
  expectError(dir / "text.nii", "NIfTI header");
  test::writeBytes(dir / "volume.xyz", data);
  expectError(dir / "volume.xyz", "unknown format");
  expectError(dir / "missing.nii.gz", "no such file");
  fs::remove_all(dir);
}

TEST(NiftiShared, MniTemplatesShareOneWorldAcrossModalities) {
  LENSROOM_SHARED_DATA_OR_SKIP(pet, "mni/PET.nii");
  // struct: PET (uint8, scl_slope 1/255) and the CT template carry srow (-2 0 0 90) (0 2 0 -126)
  // (0 0 2 -72): LAS; SPECT (int16 big-endian) carries (2 0 0 -90) (0 2 0 -126) (0 0 2 -72): RAS.
  // Same 91x109x91 grid and world, i reversed: PET voxel i is SPECT voxel 90 - i.
  glm::dmat4 las(1.0);
  las[0][0] = -2;
  las[1][1] = 2;
  las[2][2] = 2;
  las[3] = glm::dvec4(90, -126, -72, 1);
  glm::dmat4 ras = las;
  ras[0][0] = 2;
  ras[3][0] = -90;
  const Volume p = loadVolume(pet).frames[0];
  const Volume ct = loadVolume(test::sharedData("mni/scct.nii")).frames[0];
  const Volume spect = loadVolume(test::sharedData("mni/SPECT.nii")).frames[0];
  for (const Volume* v : {&p, &ct, &spect}) EXPECT_EQ(v->dims, glm::ivec3(91, 109, 91));
  EXPECT_EQ(p.worldFromVoxel, las);
  EXPECT_EQ(ct.worldFromVoxel, las);
  EXPECT_EQ(spect.worldFromVoxel, ras);
  EXPECT_EQ(orientationCode(p.worldFromVoxel), "LAS");
  EXPECT_EQ(orientationCode(spect.worldFromVoxel), "RAS");
  EXPECT_EQ(p.worldFromVoxel * glm::dvec4(10, 20, 30, 1),
            spect.worldFromVoxel * glm::dvec4(80, 20, 30, 1));
  // PET: stored max 255 times scl_slope 0.003921568859368563 (float32 1/255): 1 to float precision.
  EXPECT_NEAR(p.maxValue, 255 * 0.003921568859368563, 1e-6);
}
