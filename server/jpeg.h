#pragma once
// JPEG encoding and decoding through the TurboJPEG API of libjpeg-turbo.
//
// Threading: a JpegEncoder holds a TurboJPEG handle and is used by one thread at a time (each
// render thread owns its own).
#include <cstdint>
#include <string>
#include <vector>

#include "renderer/core/image.h"

namespace lensroom::server {

class JpegEncoder {
 public:
  JpegEncoder();
  ~JpegEncoder();
  JpegEncoder(const JpegEncoder&) = delete;
  JpegEncoder& operator=(const JpegEncoder&) = delete;
  // RGBA8 (alpha ignored) to a baseline JPEG; quality 1..100; subsampling 4:2:0 when `subsample`,
  // else 4:4:4. Throws std::runtime_error with TurboJPEG's message on failure.
  std::vector<std::uint8_t> encode(const Image& image, int quality, bool subsample);

 private:
  void* handle_ = nullptr;
};

// Decodes a JPEG to RGBA8 (alpha 255). Throws std::runtime_error on a broken stream.
Image decodeJpeg(const std::uint8_t* data, std::size_t size);

}  // namespace lensroom::server
