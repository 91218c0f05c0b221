#pragma once
// Helpers for the session's unit tests: three users of the three roles, inputs from JSON text.
#include <stdexcept>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "server/session.h"

namespace lensroom::server::test {

inline std::vector<SessionUser> threeUsers() {
  return {{"rad", "Radiologist", "radiologist", "tok-rad-0123456789"},
          {"sur", "Surgeon", "surgeon", "tok-sur-0123456789"},
          {"obs", "Observer", "observer", "tok-obs-0123456789"}};
}

// A client message's body; a test message that does not parse is a bug in the test.
inline protocol::Body parse(const std::string& text) {
  const auto r = protocol::parseClientMessage(text);
  if (!r.message) throw std::runtime_error("test message does not parse: " + r.error.message);
  return r.message->body;
}

inline const Pose& lensPose(const Session& s, const std::string& id) {
  return s.scene().findUser(id)->lens.solid.pose;
}

}  // namespace lensroom::server::test
