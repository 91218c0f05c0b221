// A checkpoint document restored into a session: restored whole, or refused with the session
// unchanged.
#include <cstdint>

#include "server/default_scene.h"
#include "server/session.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto doc = lensroom::fuzz::parseJson(data, size);
  if (!doc) return 0;
  using lensroom::server::Session;
  static const Session base(lensroom::server::builtinScene(8, 16),
                            {{"rad", "Radiologist", "radiologist", "token-radiologist-0001"},
                             {"sur", "Surgeon", "surgeon", "token-surgeon-00000001"},
                             {"obs", "Observer", "observer", "token-observer-0000001"}});
  Session s = base;
  const std::string before = s.checkpointJson().dump();
  try {
    s.restoreCheckpoint(*doc, "/nonexistent");
    (void)s.stateJson(0).dump();
  } catch (const std::exception&) {
    if (s.checkpointJson().dump() != before)
      __builtin_trap();  // a refused checkpoint changed the session
  }
  return 0;
}
