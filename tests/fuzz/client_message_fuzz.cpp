// Client messages as the server parses them: every input is valid or an error naming the field,
// and a valid one built again by the typed builder (what clients send) parses to the same message.
#include <cstdint>
#include <string_view>

#include "protocol/messages.h"
#include "tests/support/json_numbers.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto r = lensroom::protocol::parseClientMessage(text);
  if (!r.message) {
    // The error a client would get back stays small whatever it sent.
    const std::string reply = lensroom::protocol::errorMessage(r.error, r.seq)
                                  .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    if (reply.size() > 2048) __builtin_trap();
    return 0;
  }
  const nlohmann::json built = lensroom::protocol::toJson(r.message->body, r.message->seq);
  const auto again = lensroom::protocol::parseClientDocument(built);
  if (!again.message) __builtin_trap();
  if (!lensroom::test::nearlyEqual(
          lensroom::protocol::toJson(again.message->body, again.message->seq), built)) {
    __builtin_trap();
  }
  return 0;
}
