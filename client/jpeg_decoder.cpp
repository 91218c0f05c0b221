#include "client/jpeg_decoder.h"

#include <turbojpeg.h>

namespace lensroom::client {

JpegDecoder::JpegDecoder() : handle_(tjInitDecompress()) {}

JpegDecoder::~JpegDecoder() {
  if (handle_) tjDestroy(static_cast<tjhandle>(handle_));
}

bool JpegDecoder::decode(const std::uint8_t* data, std::size_t size, DecodedImage& out, std::string* why) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (handle_ == nullptr) return fail("TurboJPEG could not be initialised");
  if (data == nullptr || size == 0) return fail("empty JPEG payload");
  auto* h = static_cast<tjhandle>(handle_);
  int w = 0, hgt = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(h, data, static_cast<unsigned long>(size), &w, &hgt, &subsamp, &colorspace) != 0) {
    return fail(std::string("JPEG header: ") + tjGetErrorStr2(h));
  }
  // The protocol's viewport limit is 4096 per side.
  if (w <= 0 || hgt <= 0 || w > 4096 || hgt > 4096) return fail("JPEG of " + std::to_string(w) + "x" + std::to_string(hgt) + " pixels (1..4096 per side)");
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(w) * static_cast<std::size_t>(hgt) * 4);
  if (tjDecompress2(h, data, static_cast<unsigned long>(size), pixels.data(), w, 0, hgt, TJPF_RGBA, TJFLAG_ACCURATEDCT) != 0) {
    return fail(std::string("JPEG data: ") + tjGetErrorStr2(h));
  }
  out.width = w;
  out.height = hgt;
  out.rgba = std::move(pixels);
  return true;
}

}  // namespace lensroom::client
