#pragma once
// Lossless stills: PNG encoding and decoding through libpng's simplified API (png_image).
//
// Threading: the functions keep no state; any thread may call them.
#include <cstdint>
#include <vector>

#include "renderer/core/image.h"

namespace lensroom::server {

// RGBA8 (alpha dropped: frames are opaque) to an 8-bit RGB PNG. Throws std::runtime_error with
// libpng's message on failure.
std::vector<std::uint8_t> encodePng(const Image& image);

// Decodes a PNG to RGBA8 (alpha 255 when the file has none). Throws std::runtime_error on a
// broken stream.
Image decodePng(const std::uint8_t* data, std::size_t size);

}  // namespace lensroom::server
