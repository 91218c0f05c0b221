#pragma once
// The GLSL sources of shaders/, embedded at build time (shaders/embed.cmake).
#include <cstddef>
#include <span>
#include <string_view>

namespace lensroom::shaders {

struct Source {
  std::string_view name;  // file name in shaders/, e.g. "raycast.comp.glsl"
  std::string_view text;
};

namespace detail {
// Defined in the generated embedded_shaders.cpp.
extern const Source kSources[];
extern const std::size_t kSourceCount;
}  // namespace detail

// Every embedded shader file.
std::span<const Source> all();

// The source named `name`; throws std::out_of_range naming it when there is none.
const Source& get(std::string_view name);

}  // namespace lensroom::shaders
