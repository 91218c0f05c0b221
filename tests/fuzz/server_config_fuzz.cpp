// The server's config file: accepted or a ConfigError naming the member.
#include <cstdint>

#include "server/config.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto doc = lensroom::fuzz::parseJson(data, size);
  if (!doc) return 0;
  try {
    (void)lensroom::server::configFromJson(*doc);
  } catch (const lensroom::server::ConfigError&) {
  }
  return 0;
}
