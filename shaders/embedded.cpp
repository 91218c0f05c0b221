#include "shaders/embedded.h"

#include <stdexcept>
#include <string>

namespace lensroom::shaders {
std::span<const Source> all() {
  return {detail::kSources, detail::kSourceCount};
}

const Source& get(std::string_view name) {
  for (const Source& s : all()) {
    if (s.name == name) return s;
  }
  throw std::out_of_range("no embedded shader named '" + std::string(name) + "'");
}

}  // namespace lensroom::shaders
