#include "tests/support/test_support.h"

#include <cstdlib>
#include <cstring>

namespace lensroom::test {

std::filesystem::path sourceDir() {
  if (const char* d = std::getenv("LENSROOM_SOURCE_DIR")) return d;
  return std::filesystem::current_path();
}

std::filesystem::path sharedData(const std::string& relative) {
  std::filesystem::path p = sourceDir().parent_path() / "shared" / "data" / relative;
  std::error_code ec;
  return std::filesystem::exists(p, ec) ? p : std::filesystem::path();
}

std::filesystem::path artifactDir(const std::string& testName) {
  const char* b = std::getenv("LENSROOM_ARTIFACT_DIR");
  std::filesystem::path dir = b != nullptr ? std::filesystem::path(b)
                                           : sourceDir() / "build" / "test-artifacts";
  dir /= testName;
  std::filesystem::create_directories(dir);
  return dir;
}

bool inCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::strcmp(ci, "true") == 0;
}

}  // namespace lensroom::test
