// A server starting on a journal directory it finds: the session recovered, or a JournalError
// for the operator; records are parsed and applied like client messages.
#include <cstdint>
#include <sstream>

#include "server/default_scene.h"
#include "server/durable.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace fs = std::filesystem;
  const fs::path dir = lensroom::fuzz::scratchDir() / "recovery";
  fs::remove_all(dir);
  fs::create_directories(dir);
  lensroom::fuzz::writeScratch("recovery/journal.lrj", data, size);
  lensroom::server::ServerConfig c;
  c.journalDir = dir.string();
  c.users = {{"rad", "Radiologist", "radiologist", "token-radiologist-0001"},
             {"sur", "Surgeon", "surgeon", "token-surgeon-00000001"}};
  std::ostringstream log;
  try {
    auto j =
        lensroom::server::DurableJournal::open(c, lensroom::server::builtinScene(8, 16), dir, log);
    (void)j->takeSession().stateJson(0).dump();
  } catch (const lensroom::server::JournalError&) {
  } catch (const lensroom::SceneError&) {
  }
  return 0;
}
