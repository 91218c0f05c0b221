// A dicom file as loadVolume reads it: a volume, or a LoadError naming the file and what is wrong.
// The budget is small so that a header claiming a huge grid is refused, not allocated.
#include <cstdint>

#include "renderer/core/io/load.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = lensroom::fuzz::writeScratch("input.dcm", data, size);
  lensroom::LoadOptions o;
  o.memoryBudgetBytes = std::size_t{64} << 20;
  try {
    (void)lensroom::loadVolume(path, o);
  } catch (const lensroom::LoadError&) {
  }
  return 0;
}
