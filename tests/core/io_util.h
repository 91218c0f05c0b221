#pragma once
// Helpers for the loaders' tests.
#include <filesystem>
#include <string>

#include "renderer/core/io/load.h"

namespace lensroom::test {

// The LoadError a file gives, or "(loaded)".
inline std::string errorOf(const std::filesystem::path& p, const LoadOptions& o = {}) {
  try {
    loadVolume(p, o);
  } catch (const LoadError& e) {
    return e.what();
  }
  return "(loaded)";
}

}  // namespace lensroom::test
