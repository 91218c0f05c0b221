// A dicom file as loadVolume reads it (tests/fuzz/fuzz_util.h). The fuzzer itself calls the
// in-process reader, whose coverage it can see (loadVolume runs that reader in a child process);
// GDCM aborts on some malformed files, so ./lensroom fuzz runs this target in libFuzzer's fork
// mode, which goes on after them. The replay test goes through loadVolume, child and all.
#include <cstdint>

#include "renderer/core/io/detail.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
#ifdef LENSROOM_FUZZING
  return lensroom::fuzz::loadTarget("dcm", data, size, lensroom::io::loadDicomInProcess);
#else
  return lensroom::fuzz::loadVolumeTarget("dcm", data, size);
#endif
}
