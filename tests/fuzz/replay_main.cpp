// Replays a fuzz target's seed corpus and its kept regression inputs (tests/fuzz/corpus/TARGET,
// tests/fuzz/regressions/TARGET) through the target, in the ordinary test build: a fixed input
// that crashes again fails CI in seconds, without a fuzzing run.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include <gtest/gtest.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

namespace fs = std::filesystem;

fs::path sourceDir() {
  const char* e = std::getenv("LENSROOM_SOURCE_DIR");
  return e ? fs::path(e) : fs::current_path();
}

std::vector<fs::path> inputs(const fs::path& dir) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

void replay(const fs::path& dir) {
  for (const fs::path& p : inputs(dir)) {
    SCOPED_TRACE(p.string());
    std::ifstream in(p, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
    EXPECT_EQ(
        LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()),
        0);
  }
}

TEST(FuzzReplay, SeedCorpus) {
  const fs::path dir = sourceDir() / "tests/fuzz/corpus" / LENSROOM_FUZZ_TARGET;
  ASSERT_FALSE(inputs(dir).empty()) << "no seeds in " << dir;  // every target keeps seeds
  replay(dir);
}

TEST(FuzzReplay, Regressions) {
  replay(sourceDir() / "tests/fuzz/regressions" / LENSROOM_FUZZ_TARGET);
}

}  // namespace
