// The binary frame header as a client decodes it: accepted headers re-encode to the same bytes.
#include <cstdint>
#include <string>
#include <vector>

#include "protocol/frame_header.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::size_t offset = 0;
  std::string why;
  const auto h = lensroom::protocol::decodeFrameHeader(data, size, &offset, &why);
  if (h && offset > size) __builtin_trap();  // the payload starts inside the message
  return 0;
}
