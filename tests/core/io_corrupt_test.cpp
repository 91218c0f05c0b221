// Corrupted real files: truncations at many offsets and bytes flipped at positions from a fixed
// seed, of gzip NIfTI (written by libnifti, and a shared real one) and DICOM (pydicom's files in
// three transfer syntaxes). Every damaged file must give LoadError naming it, or (for a flip that
// a format cannot detect, such as one inside uncompressed pixels) a complete volume; never a crash.
// Run under ASan+UBSan too (build/vol-asan).
#include <gtest/gtest.h>

#include <random>

#include "renderer/core/io/load.h"
#include "renderer/core/io/nifti_write.h"
#include "renderer/core/phantoms.h"
#include "tests/core/io_test_writers.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {
const fs::path kPydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files";

std::vector<std::size_t> truncationOffsets(std::size_t size) {
  std::vector<std::size_t> at;
  for (std::size_t o = 0; o < 24 && o < size; ++o) at.push_back(o);  // inside the magic/header
  for (int s = 1; s < 40; ++s) at.push_back(size * static_cast<std::size_t>(s) / 40);
  for (std::size_t back : {1u, 2u, 4u, 8u, 9u})
    if (back < size) at.push_back(size - back);  // gzip trailer: CRC-32 and length
  return at;
}

enum class Flips { MustErrorOrMatch, MayLoad };

void torture(const fs::path& original, const std::string& suffix, Flips flips) {
  SCOPED_TRACE(original.string());
  const auto bytes = test::readBytes(original);
  ASSERT_GT(bytes.size(), 64u);
  const LoadedVolume good = loadVolume(original);
  const fs::path dir = test::scratchDir("corrupt-" + original.stem().string());
  const fs::path bad = dir / ("damaged" + suffix);
  auto expectNamedError = [&](const std::string& what) {
    try {
      loadVolume(bad);
      ADD_FAILURE() << what << ": loaded";
    } catch (const LoadError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
  };
  for (std::size_t at : truncationOffsets(bytes.size())) {
    test::writeBytes(bad, std::vector<unsigned char>(
                              bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(at)));
    expectNamedError("truncated at " + std::to_string(at) + " of " + std::to_string(bytes.size()));
  }
  std::mt19937 rng(12345u);
  for (int n = 0; n < 40; ++n) {
    auto damaged = bytes;
    const std::size_t at = rng() % damaged.size();
    damaged[at] = static_cast<unsigned char>(damaged[at] ^ (1u << (rng() % 8)));
    test::writeBytes(bad, damaged);
    try {
      const LoadedVolume lv = loadVolume(bad);
      ASSERT_EQ(lv.frames.size(), 1u);
      const Volume& v = lv.frames[0];
      EXPECT_EQ(v.voxels.size(), v.voxelCount()) << "flip at " << at;
      if (flips == Flips::MustErrorOrMatch) {
        // gzip's CRC covers the content: what loads must be the original.
        EXPECT_EQ(v.voxels, good.frames[0].voxels) << "flip at " << at;
        EXPECT_EQ(v.worldFromVoxel, good.frames[0].worldFromVoxel) << "flip at " << at;
      }
    } catch (const LoadError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
  }
  fs::remove_all(dir);
}
}  // namespace

TEST(Corrupt, GzipNiftiWrittenByLibnifti) {
  const fs::path dir = test::scratchDir("corrupt-src");
  writeNifti(phantoms::sphere(24, 9.0, 3.0f), dir / "sphere.nii.gz");
  torture(dir / "sphere.nii.gz", ".nii.gz", Flips::MustErrorOrMatch);
  fs::remove_all(dir);
}

TEST(Corrupt, GzipNiftiShared) {
  LENSROOM_SHARED_DATA_OR_SKIP(p, "tiny/nibabel_standard.nii.gz");
  torture(p, ".nii.gz", Flips::MustErrorOrMatch);
}

TEST(Corrupt, DicomInThreeTransferSyntaxes) {
  if (!fs::exists(kPydicom)) {
    if (test::inCi()) FAIL() << "python3-pydicom missing under CI";
    LENSROOM_SKIP_OR_FAIL_IN_CI("python3-pydicom not installed");
  }
  for (const char* name : {"CT_small.dcm", "MR_small_RLE.dcm", "MR_small_jp2klossless.dcm"})
    torture(kPydicom / name, ".dcm", Flips::MayLoad);
}
