#include "client/png_codec.h"

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <memory>

#include <png.h>

#include "protocol/frame_header.h"

namespace lensroom::client {

bool decodePng(const std::uint8_t* data, std::size_t size, DecodedImage& out, std::string* why,
               int expectedWidth, int expectedHeight) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (data == nullptr || size == 0) return fail("empty PNG payload");
  png_image p;
  std::memset(&p, 0, sizeof p);
  p.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&p, data, size)) {
    return fail(std::string("PNG header: ") + p.message);
  }
  // From here on libpng holds memory: every return frees it.
  auto done = [&](const std::string& w) {
    png_image_free(&p);
    return fail(w);
  };
  const long long w = p.width, h = p.height;
  const std::string dims = std::to_string(w) + "x" + std::to_string(h);
  if (w <= 0 || h <= 0 || w > protocol::kMaxFrameSide || h > protocol::kMaxFrameSide) {
    return done("PNG of " + dims + " pixels (1.." + std::to_string(protocol::kMaxFrameSide) +
                " per side)");
  }
  if (expectedWidth > 0 && (w != expectedWidth || h != expectedHeight)) {
    return done("the frame header says " + std::to_string(expectedWidth) + "x" +
                std::to_string(expectedHeight) + ", the PNG is " + dims);
  }
  p.format = PNG_FORMAT_RGBA;  // alpha 255 where the file has none
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
  if (!png_image_finish_read(&p, nullptr, pixels.data(), 0, nullptr)) {
    // finish_read frees the image itself, also on failure.
    return fail(std::string("PNG data: ") + p.message);
  }
  out.width = static_cast<int>(w);
  out.height = static_cast<int>(h);
  out.rgba = std::move(pixels);
  out.chromaSubsampled = false;
  return true;
}

namespace {
void onPngError(png_structp png, png_const_charp message) {
  auto* why = static_cast<std::string*>(png_get_error_ptr(png));
  if (why) *why = message;
  png_longjmp(png, 1);
}
void onPngWarning(png_structp, png_const_charp) {}

// The libpng calls alone, so that nothing with a destructor or a changed value lives across the
// setjmp that libpng's errors return to. False: *message says why.
bool writeWithLibpng(std::FILE* file, int width, int height, png_bytep* rows,
                     std::vector<png_text>& chunks, std::string* message) {
  png_structp png =
      png_create_write_struct(PNG_LIBPNG_VER_STRING, message, onPngError, onPngWarning);
  if (png == nullptr) {
    *message = "libpng could not be initialised";
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (info == nullptr || setjmp(png_jmpbuf(png)) != 0) {
    if (info == nullptr) *message = "libpng could not be initialised";
    png_destroy_write_struct(&png, info ? &info : nullptr);
    return false;
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (!chunks.empty()) png_set_text(png, info, chunks.data(), static_cast<int>(chunks.size()));
  png_set_rows(png, info, rows);
  png_write_png(png, info, PNG_TRANSFORM_IDENTITY, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}
}  // namespace

bool writePng(const std::filesystem::path& path, const DecodedImage& image,
              const std::vector<std::pair<std::string, std::string>>& text, std::string* why) {
  std::string message;
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != static_cast<std::size_t>(image.width) * image.height * 4) {
    if (why) *why = "no image to write";
    return false;
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "wb"),
                                                       &std::fclose);
  if (!file) {
    if (why) *why = path.string() + ": " + std::strerror(errno);
    return false;
  }
  // Rows as RGB, and the text chunks' C strings, outlive the setjmp below.
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(image.width) * image.height * 3);
  for (std::size_t i = 0, n = rgb.size() / 3; i < n; ++i)
    std::memcpy(&rgb[i * 3], &image.rgba[i * 4], 3);
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.height));
  for (std::size_t y = 0; y < rows.size(); ++y) rows[y] = &rgb[y * image.width * 3];
  std::vector<png_text> chunks(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    std::memset(&chunks[i], 0, sizeof chunks[i]);
    chunks[i].compression = PNG_ITXT_COMPRESSION_NONE;  // iTXt: UTF-8 text (names)
    chunks[i].key = const_cast<char*>(text[i].first.c_str());
    chunks[i].text = const_cast<char*>(text[i].second.c_str());
  }
  bool ok = writeWithLibpng(file.get(), image.width, image.height, rows.data(), chunks, &message);
  if (std::fclose(file.release()) != 0 && ok) {
    ok = false;
    message = path.string() + ": " + std::strerror(errno);
  }
  if (!ok) {
    std::error_code ec;
    std::filesystem::remove(path, ec);
    if (why) *why = "PNG " + path.string() + ": " + message;
  }
  return ok;
}

}  // namespace lensroom::client
