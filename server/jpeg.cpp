#include "server/jpeg.h"

#include <stdexcept>

#include <turbojpeg.h>

namespace lensroom::server {

JpegEncoder::JpegEncoder() : handle_(tjInitCompress()) {
  if (handle_ == nullptr)
    throw std::runtime_error(std::string("tjInitCompress: ") + tjGetErrorStr());
}

JpegEncoder::~JpegEncoder() {
  if (handle_ != nullptr) tjDestroy(handle_);
}

std::vector<std::uint8_t> JpegEncoder::encode(const Image& image, int quality, bool subsample) {
  unsigned char* out = nullptr;
  unsigned long size = 0;
  const int rc =
      tjCompress2(handle_, image.rgba.data(), image.width, 0, image.height, TJPF_RGBA, &out, &size,
                  subsample ? TJSAMP_420 : TJSAMP_444, quality, TJFLAG_ACCURATEDCT);
  if (rc != 0) {
    if (out != nullptr) tjFree(out);
    throw std::runtime_error(std::string("tjCompress2: ") + tjGetErrorStr2(handle_));
  }
  std::vector<std::uint8_t> bytes(out, out + size);
  tjFree(out);
  return bytes;
}

Image decodeJpeg(const std::uint8_t* data, std::size_t size) {
  tjhandle h = tjInitDecompress();
  if (h == nullptr) throw std::runtime_error(std::string("tjInitDecompress: ") + tjGetErrorStr());
  int w = 0, hgt = 0, sub = 0, cs = 0;
  // TurboJPEG takes a non-const pointer for historical reasons; it does not write through it.
  auto* src = const_cast<unsigned char*>(data);
  if (tjDecompressHeader3(h, src, static_cast<unsigned long>(size), &w, &hgt, &sub, &cs) != 0) {
    const std::string why = tjGetErrorStr2(h);
    tjDestroy(h);
    throw std::runtime_error("JPEG header: " + why);
  }
  Image img(w, hgt);
  if (tjDecompress2(h, src, static_cast<unsigned long>(size), img.rgba.data(), w, 0, hgt, TJPF_RGBA,
                    TJFLAG_ACCURATEDCT) != 0) {
    const std::string why = tjGetErrorStr2(h);
    tjDestroy(h);
    throw std::runtime_error("JPEG decode: " + why);
  }
  tjDestroy(h);
  return img;
}

}  // namespace lensroom::server
