#pragma once
// JPEG to RGBA8 through the TurboJPEG API (the client's own: the client links no renderer code).
#include <cstdint>
#include <string>
#include <vector>

namespace lensroom::client {

struct DecodedImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgba;  // rows top to bottom, alpha 255
  bool chromaSubsampled = false;   // a JPEG with subsampled chroma (4:2:0, 4:2:2, ...)
};

class JpegDecoder {
 public:
  JpegDecoder();
  ~JpegDecoder();
  JpegDecoder(const JpegDecoder&) = delete;
  JpegDecoder& operator=(const JpegDecoder&) = delete;
  // False (and *why) for a stream TurboJPEG cannot decode, with a warning, with more scans than
  // libjpeg-turbo's limit (a progressive JPEG of thousands of scans takes seconds to decode), of
  // a side beyond protocol::kMaxFrameSide, or (when expectedWidth > 0) of another size than
  // expected. The sizes are checked from the JPEG's header before anything is allocated.
  bool decode(const std::uint8_t* data, std::size_t size, DecodedImage& out,
              std::string* why = nullptr, int expectedWidth = 0, int expectedHeight = 0);

 private:
  void* handle_ = nullptr;
};

}  // namespace lensroom::client
