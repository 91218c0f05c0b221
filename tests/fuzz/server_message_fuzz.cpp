// Text messages from a server, as the client checks them before keeping anything: checked, or
// refused with a reason; a checked message can be copied and printed (its depth is bounded).
#include <cstdint>
#include <string>

#include "client/session.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::string type;
  try {
    const nlohmann::json j = lensroom::client::checkServerMessage(text, &type);
    const nlohmann::json copy = j;
    (void)copy.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  } catch (const std::exception&) {
  }
  return 0;
}
