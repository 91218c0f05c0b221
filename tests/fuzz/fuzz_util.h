#pragma once
// Shared by the fuzz targets: a private scratch file for loaders that read paths, and a JSON parse
// that gives up on input that is not JSON (the targets test what comes after parsing).
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "renderer/core/io/load.h"

namespace lensroom::fuzz {

// A folder of this process's own (in /dev/shm when it exists: no disk writes per input).
inline const std::filesystem::path& scratchDir() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path base = std::filesystem::exists("/dev/shm")
                                           ? std::filesystem::path("/dev/shm")
                                           : std::filesystem::temp_directory_path();
    auto d = base / ("lensroom-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

// Writes the input to scratchDir()/name and returns the path.
inline std::filesystem::path writeScratch(const std::string& name, const std::uint8_t* data,
                                          std::size_t size) {
  const auto path = scratchDir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

// JSON text, or nothing. Nesting beyond 64 levels is refused while parsing, as every reader of
// untrusted JSON in the project does.
inline std::optional<nlohmann::json> parseJson(const std::uint8_t* data, std::size_t size) {
  try {
    auto cb = [](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
      if (depth > 64) throw std::runtime_error("too deep");
      return true;
    };
    return nlohmann::json::parse(data, data + size, cb);
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// A file of one format through `load` (loadVolume, or an in-process reader that loadVolume runs in
// a child process, where a fuzzer would not see its coverage): a volume or a LoadError. The budget
// is small so that a header claiming a huge grid is refused, not allocated.
template <typename Load>
int loadTarget(const char* extension, const std::uint8_t* data, std::size_t size, Load load) {
  const auto path = writeScratch(std::string("input.") + extension, data, size);
  LoadOptions o;
  o.memoryBudgetBytes = std::size_t{64} << 20;
  try {
    (void)load(path, o);
  } catch (const LoadError&) {
  }
  return 0;
}

// Through loadVolume (its extension picks the loader).
inline int loadVolumeTarget(const char* extension, const std::uint8_t* data, std::size_t size) {
  return loadTarget(
      extension, data, size,
      [](const std::filesystem::path& p, const LoadOptions& o) { return loadVolume(p, o); });
}

}  // namespace lensroom::fuzz
