// A nrrd file as loadVolume reads it (tests/fuzz/fuzz_util.h).
#include <cstdint>

#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return lensroom::fuzz::loadVolumeTarget("nrrd", data, size);
}
