// A journal file as recovery and replay read it: every record up to the first bad one, and the
// bad one named (never a crash, never a read past the file).
#include <cstdint>

#include "server/journal.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = lensroom::fuzz::writeScratch("journal.lrj", data, size);
  try {
    const auto r = lensroom::server::readJournal(path);
    if (r.goodBytes > size) __builtin_trap();
  } catch (const lensroom::server::JournalError&) {
  }
  return 0;
}
