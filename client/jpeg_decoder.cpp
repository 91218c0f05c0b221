#include "client/jpeg_decoder.h"

#include <turbojpeg.h>

#include "protocol/frame_header.h"

namespace lensroom::client {

JpegDecoder::JpegDecoder() : handle_(tjInitDecompress()) {}

JpegDecoder::~JpegDecoder() {
  if (handle_) tjDestroy(static_cast<tjhandle>(handle_));
}

bool JpegDecoder::decode(const std::uint8_t* data, std::size_t size, DecodedImage& out,
                         std::string* why, int expectedWidth, int expectedHeight) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (handle_ == nullptr) return fail("TurboJPEG could not be initialised");
  if (data == nullptr || size == 0) return fail("empty JPEG payload");
  auto* h = static_cast<tjhandle>(handle_);
  int w = 0, hgt = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(h, data, static_cast<unsigned long>(size), &w, &hgt, &subsamp,
                          &colorspace) != 0) {
    return fail(std::string("JPEG header: ") + tjGetErrorStr2(h));
  }
  const std::string dims = std::to_string(w) + "x" + std::to_string(hgt);
  if (w <= 0 || hgt <= 0 || w > protocol::kMaxFrameSide || hgt > protocol::kMaxFrameSide) {
    return fail("JPEG of " + dims + " pixels (1.." + std::to_string(protocol::kMaxFrameSide) +
                " per side)");
  }
  if (expectedWidth > 0 && (w != expectedWidth || hgt != expectedHeight)) {
    return fail("the frame header says " + std::to_string(expectedWidth) + "x" +
                std::to_string(expectedHeight) + ", the JPEG is " + dims);
  }
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(w) * static_cast<std::size_t>(hgt) * 4);
  // LIMITSCANS: libjpeg-turbo's cap on progressive scans; a warning (corrupt data) is a failure
  // too.
  const int flags = TJFLAG_ACCURATEDCT | TJFLAG_LIMITSCANS | TJFLAG_STOPONWARNING;
  if (tjDecompress2(h, data, static_cast<unsigned long>(size), pixels.data(), w, 0, hgt, TJPF_RGBA,
                    flags) != 0) {
    return fail(std::string("JPEG data: ") + tjGetErrorStr2(h));
  }
  out.width = w;
  out.height = hgt;
  out.rgba = std::move(pixels);
  out.chromaSubsampled = subsamp != TJSAMP_444 && subsamp != TJSAMP_GRAY;
  return true;
}

}  // namespace lensroom::client
