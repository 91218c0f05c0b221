#pragma once
// Image files through OpenImageIO: the frames and reference images that tools, tests and
// benchmarks write and read.
#include <filesystem>

#include "renderer/core/image.h"

namespace lensroom {

// PNG (or any format OpenImageIO writes, chosen by extension). Throws ImageError naming the file.
void writeImage(const std::filesystem::path& path, const Image& image);
// Reads 1-4 channel 8/16-bit images into RGBA8. Throws ImageError naming the file.
Image readImage(const std::filesystem::path& path);

}  // namespace lensroom
