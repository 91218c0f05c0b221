#pragma once
// The wire protocol's version and the project's version, the one place both are set.
#include <string_view>

namespace lensroom::protocol {

inline constexpr int kProtocolVersion = 1;

// The project version (CMake's PROJECT_VERSION).
std::string_view projectVersion();

}  // namespace lensroom::protocol
