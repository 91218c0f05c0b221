// The memory budget counts what a load really holds: a NIfTI's raw samples are read whole and held
// next to their float conversion, and a scene's datasets share one budget, each checked from its
// header before its data is read. Files are NIfTI-1 written byte by byte
// (tests/core/io_test_writers.h) and gzip'd with zlib; the real Colin27 head is compared with the
// process's RSS.
#include <gtest/gtest.h>

#include <zlib.h>

#include <fstream>
#include <string>

#include "renderer/core/io/load.h"
#include "renderer/core/scene_file.h"
#include "tests/core/io_test_writers.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {

// A .nii.gz of n^3 samples of the given NIfTI datatype, with its last `cut` bytes (the gzip
// trailer and some data) removed: any read of its data fails, so a refusal that names the budget
// was made from the header alone.
fs::path writeNiftiGz(const fs::path& file, int n, short datatype, short bitpix, std::size_t cut) {
  test::Nifti1Spec s;
  s.dims[0] = s.dims[1] = s.dims[2] = static_cast<short>(n);
  s.datatype = datatype;
  s.bitpix = bitpix;
  std::vector<unsigned char> data(static_cast<std::size_t>(n) * n * n * (bitpix / 8));
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<unsigned char>(i * 31 + 7);
  const std::vector<unsigned char> nii = test::nifti1(s, data);
  gzFile g = gzopen(file.string().c_str(), "wb");
  gzwrite(g, nii.data(), static_cast<unsigned>(nii.size()));
  gzclose(g);
  if (cut) fs::resize_file(file, fs::file_size(file) - cut);
  return file;
}

std::string errorOf(const fs::path& p, const LoadOptions& o) {
  try {
    loadVolume(p, o);
  } catch (const BudgetError& e) {
    return std::string("budget: ") + e.what();
  } catch (const LoadError& e) {
    return e.what();
  }
  return "(loaded)";
}

std::size_t residentBytes() {
  std::ifstream f("/proc/self/statm");
  std::size_t size = 0, resident = 0;
  f >> size >> resident;
  return resident * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
}
}  // namespace

// 10^3 float64 samples: 4000 bytes as float, 8000 raw, 12000 while converting.
TEST(MemoryBudget, NiftiRawSamplesCountWhileConverting) {
  const fs::path dir = test::scratchDir("budget-raw");
  const fs::path cut = writeNiftiGz(dir / "f64.nii.gz", 10, 64, 64, 200);
  LoadOptions o;
  EXPECT_NE(errorOf(cut, o).find("truncated or corrupt"), std::string::npos) << errorOf(cut, o);
  o.memoryBudgetBytes = 6000;  // room for the floats, not for the floats and the raw samples
  const std::string e = errorOf(cut, o);
  EXPECT_EQ(e.rfind("budget: ", 0), 0u) << e;
  EXPECT_NE(e.find("of the file's samples while converting"), std::string::npos) << e;
  const fs::path whole = writeNiftiGz(dir / "whole.nii.gz", 10, 64, 64, 0);
  EXPECT_EQ(errorOf(whole, o).rfind("budget: ", 0), 0u);
  o.memoryBudgetBytes = 12000;
  const LoadedVolume lv = loadVolume(whole, o);
  EXPECT_EQ(lv.peakBytes, 12000u);
  EXPECT_EQ(lv.bytes(), sizeof(Volume) + 4000u);
  fs::remove_all(dir);
}

// A scene whose second dataset would go over the budget fails before that dataset is read, naming
// it, what it needs, what the first holds and the budget.
TEST(MemoryBudget, SceneDatasetsShareOneBudget) {
  const fs::path dir = test::scratchDir("budget-scene");
  writeNiftiGz(dir / "a.nii.gz", 64, 2, 8, 0);     // uint8: 1 MiB float + 0.25 MiB raw
  writeNiftiGz(dir / "b.nii.gz", 64, 4, 16, 300);  // int16: 1 MiB float + 0.5 MiB raw, cut
  const nlohmann::json doc = nlohmann::json::parse(R"({
    "format": "lensroom-scene", "version": 1,
    "datasets": [{"id": "head", "path": "a.nii.gz"}, {"id": "brain", "path": "b.nii.gz"}]})");
  MemoryBudget budget(std::size_t{2} << 20, "memory_budget_mb 2");
  const DatasetLoader loader = [&](const fs::path& p, const LoadOptions& o) {
    return LoadedDataset(budget.load(p, o));
  };
  std::string e = "(loaded)";
  try {
    sceneFromJson(doc, dir, loader);
  } catch (const SceneError& err) {
    e = err.what();
  }
  EXPECT_EQ(e.rfind("/datasets/1/path: " + (dir / "b.nii.gz").string() +
                        ": needs 1.5 MiB to load, "
                        "but earlier datasets hold 1.0 MiB of memory_budget_mb 2 (2.0 MiB)",
                    0),
            0u)
      << e;
  EXPECT_NE(e.find("refused before its data was read"), std::string::npos) << e;
  EXPECT_EQ(budget.used(), sizeof(Volume) + (std::size_t{1} << 20));
  fs::remove_all(dir);
}

// What the budget counts is what the process holds: the Colin27 head (181x217x181 uint8) grows
// the resident set by its float samples, and the raw copy is gone once the load returns.
TEST(MemoryBudget, CountsTheBytesTheProcessHolds) {
  const fs::path ch2 = test::sourceDir() / "data/default/ch2.nii.gz";
  if (!fs::exists(ch2))
    LENSROOM_SKIP_OR_FAIL_IN_CI("data/default/ch2.nii.gz missing (./lensroom data)");
  MemoryBudget budget(std::size_t{1} << 30);
  const std::size_t before = residentBytes();
  const LoadedVolume lv = budget.load(ch2, {});
  const std::size_t grown = residentBytes() - before;
  const std::size_t floats = std::size_t{181} * 217 * 181 * sizeof(float);
  EXPECT_EQ(budget.used(), sizeof(Volume) + floats);
  EXPECT_EQ(lv.peakBytes, floats + floats / 4);
  EXPECT_NEAR(static_cast<double>(grown), static_cast<double>(budget.used()), 0.15 * floats);
}
