#include "server/png.h"

#include <cstring>
#include <stdexcept>
#include <string>

#include <png.h>

namespace lensroom::server {

std::vector<std::uint8_t> encodePng(const Image& image) {
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(image.width) * image.height * 3);
  for (std::size_t i = 0, n = rgb.size() / 3; i < n; ++i)
    std::memcpy(&rgb[i * 3], &image.rgba[i * 4], 3);
  png_image p;
  std::memset(&p, 0, sizeof p);
  p.version = PNG_IMAGE_VERSION;
  p.width = static_cast<png_uint_32>(image.width);
  p.height = static_cast<png_uint_32>(image.height);
  p.format = PNG_FORMAT_RGB;
  // FAST: a lower zlib level and no filter search; an interactive meeting cannot wait for the
  // last per cent of size.
  p.flags = PNG_IMAGE_FLAG_FAST;
  png_alloc_size_t size = PNG_IMAGE_PNG_SIZE_MAX(p);
  std::vector<std::uint8_t> out(size);
  if (!png_image_write_to_memory(&p, out.data(), &size, 0, rgb.data(), 0, nullptr)) {
    const std::string why = p.message;
    png_image_free(&p);
    throw std::runtime_error("PNG encode: " + why);
  }
  out.resize(size);
  return out;
}

Image decodePng(const std::uint8_t* data, std::size_t size) {
  png_image p;
  std::memset(&p, 0, sizeof p);
  p.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&p, data, size)) {
    throw std::runtime_error(std::string("PNG header: ") + p.message);
  }
  p.format = PNG_FORMAT_RGBA;
  Image img(static_cast<int>(p.width), static_cast<int>(p.height));
  if (!png_image_finish_read(&p, nullptr, img.rgba.data(), 0, nullptr)) {
    const std::string why = p.message;
    png_image_free(&p);
    throw std::runtime_error("PNG decode: " + why);
  }
  return img;
}

}  // namespace lensroom::server
