#pragma once
// PNG for the client through libpng: decoding lossless frames (codec 2) and writing saved views.
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "client/jpeg_decoder.h"  // DecodedImage

namespace lensroom::client {

// False (and *why) for a stream libpng cannot decode, of a side beyond protocol::kMaxFrameSide,
// or (when expectedWidth > 0) of another size than expected. The sizes are checked from the PNG's
// header before the pixels are allocated.
bool decodePng(const std::uint8_t* data, std::size_t size, DecodedImage& out,
               std::string* why = nullptr, int expectedWidth = 0, int expectedHeight = 0);

// Writes `image` as an 8-bit RGB PNG with iTXt chunks (keyword, UTF-8 text; keywords are 1-79
// Latin-1 characters, e.g. "Title", "Description", "Software"). False (and *why) on failure; a
// partial file is removed.
bool writePng(const std::filesystem::path& path, const DecodedImage& image,
              const std::vector<std::pair<std::string, std::string>>& text,
              std::string* why = nullptr);

}  // namespace lensroom::client
