// OpenIGTLink messages as the client's tracker thread decodes them: the first 58 bytes are the
// header, the rest the body as read (which may disagree with the header). A pose comes only whole
// and finite; everything else is dropped or ignored, and nothing is read past either buffer.
#include <cmath>
#include <cstdint>
#include <vector>

#include "client/tracker.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lensroom::client;
  if (size < kIgtlHeaderBytes) return 0;
  // Copies, so that ASan sees the exact extent of each buffer.
  const std::vector<std::uint8_t> header(data, data + kIgtlHeaderBytes);
  const std::vector<std::uint8_t> body(data + kIgtlHeaderBytes, data + size);
  for (const char* device : {"", "Tracker"}) {
    const IgtlMessage m = decodeIgtlMessage(header.data(), body.data(), body.size(), device);
    if (m.pose) {
      const auto& p = *m.pose;
      if (!std::isfinite(p.position.x) || !std::isfinite(p.position.y) ||
          !std::isfinite(p.position.z) || !(std::abs(glm::length(p.orientation) - 1.0) < 1e-6)) {
        __builtin_trap();  // a pose that is not whole and finite reached the caller
      }
    }
  }
  return 0;
}
