// A NRRD file as loadVolume reads it (tests/fuzz/fuzz_util.h). The fuzzer itself calls the
// in-process reader, whose coverage it can see (loadVolume runs it in a child process). teem
// leaks on malformed headers and the child's leaks die with it, so ./lensroom fuzz runs this
// target with leak detection off. The replay test goes through loadVolume, child and all.
#include <cstdint>

#include "renderer/core/io/detail.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
#ifdef LENSROOM_FUZZING
  return lensroom::fuzz::loadTarget("nrrd", data, size, lensroom::io::loadNrrdInProcess);
#else
  return lensroom::fuzz::loadVolumeTarget("nrrd", data, size);
#endif
}
