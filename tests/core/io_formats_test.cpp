// NRRD, image stacks, InVesalius projects and registration transforms. NRRD headers are written
// here as text per the NRRD0004 specification; stacks through OpenImageIO; the InVesalius CT is
// compared voxel for voxel with the shared independently converted NIfTI of the same project.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <fstream>

#include "renderer/core/io/load.h"
#include "renderer/core/transform_io.h"
#include "tests/core/io_test_writers.h"
#include "tests/core/io_util.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {
glm::dvec3 world(const Volume& v, double i, double j, double k) {
  return glm::dvec3(v.worldFromVoxel * glm::dvec4(i, j, k, 1.0));
}
void writeText(const fs::path& p, const std::string& s) {
  std::ofstream(p) << s;
}
using lensroom::test::errorOf;
}  // namespace

TEST(Nrrd, DetachedHeaderWithSpaceDirectionsInLps) {
  const fs::path dir = test::scratchDir("nrrd");
  // 2x3x4 int16 big-endian, value = 10 * linear index - 50.
  test::Bytes raw(0, true);
  for (int n = 0; n < 24; ++n) raw.append(static_cast<std::int16_t>(10 * n - 50));
  test::writeBytes(dir / "v.raw", raw.b);
  writeText(dir / "v.nhdr",
            "NRRD0004\ntype: short\ndimension: 3\nspace: left-posterior-superior\n"
            "sizes: 2 3 4\nspace directions: (0.5,0,0) (0,0.75,0) (0,0,2)\n"
            "space origin: (10,20,30)\nendian: big\nencoding: raw\ndata file: v.raw\n");
  const LoadedVolume lv = loadVolume(dir / "v.nhdr");
  const Volume& v = lv.frames[0];
  EXPECT_EQ(lv.format, "nrrd");
  EXPECT_EQ(v.dims, glm::ivec3(2, 3, 4));
  EXPECT_EQ(v.storedType, VoxelType::Int16);
  EXPECT_EQ(v.at(1, 2, 3), 10.0f * 23 - 50);
  // LPS (10, 20, 30) + (0.5, 0.75, 2) -> RAS (-10.5, -20.75, 32); binary fractions: exact.
  EXPECT_EQ(world(v, 1, 1, 1), glm::dvec3(-10.5, -20.75, 32));
  EXPECT_EQ(orientationCode(v.worldFromVoxel), "LPS");
  // Attached, RAS, float, with a lie: sizes larger than the data.
  std::string attached =
      "NRRD0004\ntype: float\ndimension: 3\nspace: RAS\nsizes: 50 50 50\n"
      "space directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\nendian: little\n\n";
  attached += std::string(16, '\0');
  writeText(dir / "lie.nrrd", attached);
  EXPECT_NE(errorOf(dir / "lie.nrrd").find((dir / "lie.nrrd").string()), std::string::npos);
  writeText(dir / "zero.nhdr",
            "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 3 4\nspacings: 1 0 1\n"
            "endian: big\nencoding: raw\ndata file: v.raw\n");
  EXPECT_NE(errorOf(dir / "zero.nhdr").find("spacing"), std::string::npos);
  fs::remove_all(dir);
}

// teem's nrrdLoad also reads text tables, PNM and VTK files (and its text reader leaks on
// malformed ones): a .nrrd or .nhdr must start with the NRRD magic to reach it.
TEST(Nrrd, OnlyFilesWithTheNrrdMagicReachTeem) {
  const fs::path dir = test::scratchDir("nrrd-magic");
  for (const std::string& text :
       {std::string("1 2 3\n4 5 6\n"), std::string("P2\n2 2\n255\n0 1 2 3\n"),
        std::string("NRRD\ntype: uint8\n"), std::string("nrrd0004\n"),
        std::string("NRRD0004ndimension: 3\n"), std::string("NRRD0009\n"), std::string("")}) {
    SCOPED_TRACE(text);
    writeText(dir / "t.nrrd", text);
    EXPECT_NE(errorOf(dir / "t.nrrd").find("not a NRRD file"), std::string::npos)
        << errorOf(dir / "t.nrrd");
  }
  writeText(dir / "ok.nrrd",
            "NRRD0005\ntype: uint8\ndimension: 3\nsizes: 2 1 1\nencoding: ascii\n\n7 9\n");
  const LoadedVolume lv = loadVolume(dir / "ok.nrrd");
  EXPECT_EQ(lv.frames.at(0).voxels, (std::vector<float>{7.0f, 9.0f}));
  fs::remove_all(dir);
}

TEST(Stack, SixteenBitPngSlicesInNaturalOrder) {
  const fs::path dir = test::scratchDir("stack");
  // slice2 before slice10: natural order. Pixel (x, y) of slice k = 1000 k + 10 y + x.
  const int w = 5, h = 3;
  for (int k : {1, 2, 10}) {
    std::vector<std::uint16_t> px;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) px.push_back(static_cast<std::uint16_t>(1000 * k + 10 * y + x));
    auto out = OIIO::ImageOutput::create("png");
    ASSERT_TRUE(out);
    const fs::path p = dir / ("slice" + std::to_string(k) + ".png");
    ASSERT_TRUE(out->open(p.string(), OIIO::ImageSpec(w, h, 1, OIIO::TypeDesc::UINT16)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT16, px.data()));
    out->close();
  }
  EXPECT_NE(errorOf(dir).find("spacing"), std::string::npos);
  LoadOptions o;
  o.stackSpacing = glm::dvec3(0.5, 0.5, 2.0);
  const LoadedVolume lv = loadVolume(dir, o);
  const Volume& v = lv.frames[0];
  EXPECT_EQ(lv.format, "stack");
  EXPECT_EQ(v.dims, glm::ivec3(5, 3, 3));
  EXPECT_EQ(v.storedType, VoxelType::UInt16);
  EXPECT_EQ(v.at(4, 2, 1), 2000.0f + 24);
  EXPECT_EQ(v.at(4, 2, 2), 10000.0f + 24);
  EXPECT_EQ(v.spacing(), glm::dvec3(0.5, 0.5, 2.0));
  o.stackSpacing = glm::dvec3(0.5, -1, 2.0);
  EXPECT_NE(errorOf(dir, o).find("positive"), std::string::npos);
  // 8-bit TIFF slices; a slice of another size is refused naming it.
  const fs::path tif = dir / "tif";
  fs::create_directories(tif);
  for (int k = 0; k < 2; ++k) {
    std::vector<std::uint8_t> px(12, static_cast<std::uint8_t>(7 + k));
    auto out = OIIO::ImageOutput::create("tiff");
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open((tif / ("s" + std::to_string(k) + ".tif")).string(),
                          OIIO::ImageSpec(4, 3, 1, OIIO::TypeDesc::UINT8)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
  }
  o.stackSpacing = glm::dvec3(1.0);
  const Volume t = loadVolume(tif, o).frames[0];
  EXPECT_EQ(t.dims, glm::ivec3(4, 3, 2));
  EXPECT_EQ(t.storedType, VoxelType::UInt8);
  EXPECT_EQ(t.at(3, 2, 1), 8.0f);
  {
    std::vector<std::uint8_t> px(20, 1);
    auto out = OIIO::ImageOutput::create("tiff");
    ASSERT_TRUE(
        out->open((tif / "s2.tif").string(), OIIO::ImageSpec(5, 4, 1, OIIO::TypeDesc::UINT8)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
  }
  EXPECT_NE(errorOf(tif, o).find("s2.tif"), std::string::npos);
  fs::remove_all(dir);
}

TEST(Inv3, CraniumMatchesTheIndependentConversion) {
  const fs::path inv3 = "/usr/share/doc/invesalius-examples/examples/Cranium.inv3";
  if (!fs::exists(inv3)) {
    if (test::inCi()) FAIL() << "invesalius-examples missing under CI";
    LENSROOM_SKIP_OR_FAIL_IN_CI("invesalius-examples not installed");
  }
  const LoadedVolume lv = loadVolume(inv3);
  const Volume& v = lv.frames[0];
  // main.plist: shape (108, 256, 256) z-y-x, dtype int16, spacing 0.9570312 0.9570312 1.5.
  EXPECT_EQ(v.dims, glm::ivec3(256, 256, 108));
  EXPECT_EQ(v.storedType, VoxelType::Int16);
  EXPECT_NEAR(v.spacing().x, 0.95703119999999997, 1e-12);
  EXPECT_EQ(v.spacing().z, 1.5);
  EXPECT_EQ(v.minValue, -1024.0f);  // shared README: HU -1024..2986
  EXPECT_EQ(v.maxValue, 2986.0f);
  LENSROOM_SHARED_DATA_OR_SKIP(converted, "ct/ct_head_invesalius_hu.nii.gz");
  const Volume ref = loadVolume(converted).frames[0];
  ASSERT_EQ(ref.dims, v.dims);
  EXPECT_EQ(ref.voxels, v.voxels);
  // The converted file stores its affine as float32: 1e-4 mm covers that rounding.
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(ref.worldFromVoxel[c][r], v.worldFromVoxel[c][r], 1e-4);
}

TEST(Inv3, CorruptArchivesAreRefused) {
  const fs::path dir = test::scratchDir("inv3");
  test::writeBytes(dir / "junk.inv3", {0x1f, 0x8b, 8, 0, 1, 2, 3});
  EXPECT_NE(errorOf(dir / "junk.inv3").find((dir / "junk.inv3").string()), std::string::npos);
  const fs::path inv3 = "/usr/share/doc/invesalius-examples/examples/Cranium.inv3";
  if (fs::exists(inv3)) {
    auto bytes = test::readBytes(inv3);
    bytes.resize(bytes.size() / 2);
    test::writeBytes(dir / "half.inv3", bytes);
    EXPECT_NE(errorOf(dir / "half.inv3").find("half.inv3"), std::string::npos);
  }
  fs::remove_all(dir);
}

TEST(Transforms, JsonAndItkAgreeWithClosedForms) {
  const glm::dmat4 t =
      parseTransformJson(R"({"matrix": [[1,0,0,5],[0,1,0,6],[0,0,1,7],[0,0,0,1]]})", "t");
  EXPECT_EQ(glm::dvec3(t * glm::dvec4(1, 2, 3, 1)), glm::dvec3(6, 8, 10));
  // ITK: translation (1, 2, 3) in LPS, fixed -> moving. referenceFromMoving in RAS is the inverse
  // of RAS translation (-1, -2, 3): (1, 2, -3).
  const std::string itk =
      "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\n"
      "Parameters: 1 0 0 0 1 0 0 0 1 1 2 3\nFixedParameters: 0 0 0\n";
  EXPECT_EQ(glm::dvec3(parseItkTransform(itk, "i") * glm::dvec4(0, 0, 0, 1)), glm::dvec3(1, 2, -3));
  // 90 degrees about LPS z (x -> y) around centre (10, 0, 0): y = A(x - c) + c. The point
  // x = (10, 5, 0) LPS maps to (5, 0, 0) LPS; in RAS, moving (-5, 0, 0) <- fixed (-10, -5, 0).
  const std::string rot =
      "#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\n"
      "Parameters: 0 -1 0 1 0 0 0 0 1 0 0 0\nFixedParameters: 10 0 0\n";
  const glm::dvec3 back = glm::dvec3(parseItkTransform(rot, "r") * glm::dvec4(-5, 0, 0, 1));
  EXPECT_NEAR(back.x, -10, 1e-12);  // one inverse of an exact matrix: rounding only
  EXPECT_NEAR(back.y, -5, 1e-12);
  EXPECT_THROW(parseTransformJson(R"([[1,0,0,0],[0,0,0,0],[0,0,1,0],[0,0,0,1]])", "s"),
               TransformError);
  EXPECT_THROW(parseTransformJson(R"([1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,2])", "p"), TransformError);
  EXPECT_THROW(
      parseItkTransform("#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\n"
                        "Parameters: 1 0 0 0 nan 0 0 0 1 0 0 0\n",
                        "n"),
      TransformError);
  EXPECT_THROW(parseTransformJson("{", "bad"), TransformError);
}

TEST(Transforms, RegistrationAppliedByTheLoader) {
  const fs::path dir = test::scratchDir("registration");
  test::Nifti1Spec s;
  s.sformCode = 1;
  test::Bytes d(0);
  for (int n = 0; n < 24; ++n) d.append(static_cast<std::int16_t>(n));
  test::writeBytes(dir / "v.nii", test::nifti1(s, d.b));
  writeText(dir / "m.json", R"({"matrix": [[1,0,0,100],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})");
  LoadOptions o;
  o.registrationFile = dir / "m.json";
  const LoadedVolume lv = loadVolume(dir / "v.nii", o);
  EXPECT_EQ(world(lv.frames[0], 1, 1, 1), glm::dvec3(101, 1, 1));
  ASSERT_TRUE(lv.registration.has_value());
  writeText(dir / "bad.json", R"([[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,0,1]])");
  o.registrationFile = dir / "bad.json";
  EXPECT_NE(errorOf(dir / "v.nii", o).find("singular"), std::string::npos);
  fs::remove_all(dir);
}
