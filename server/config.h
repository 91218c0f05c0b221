#pragma once
// The server's configuration file (JSON; README.md "Server", deploy/lensroom.example.json).
// Unknown members are refused with their JSON pointer, like scene files.
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/messages.h"
#include "server/authority.h"

namespace lensroom::server {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct UserConfig {
  std::string id;
  std::string name;
  std::string role;
  std::string token;  // empty: generated at start and printed
};

struct ServerConfig {
  // listen
  std::string listenAddress = "127.0.0.1";
  int port = 8610;                       // 0: any free port (tests)
  std::string tlsCert, tlsKey;           // both or neither; none: plain WebSocket
  std::vector<std::string> allowedOrigins;  // empty: any Origin (or none) is accepted
  // session
  std::string scene;                     // scene file; "" = scenes/default.json or built-in
  std::vector<UserConfig> users;         // empty: radiologist, surgeon, observer, tokens generated
  std::string renderer = "gl";           // gl | cpu (gl falls back to cpu when EGL fails)
  // "authority": rules replacing the default rule of the same (actor, action, target) or added
  // to the table (AuthorityTable::withOverrides).
  std::vector<Rule> authorityRules;
  // limits
  std::size_t maxMessageBytes = 64 * 1024;   // larger messages close the connection with 1009
  double rateMessagesPerS = 200.0;           // per connection, token bucket
  double rateBurst = 100.0;
  int authTimeoutS = 5;                      // hello must arrive within this
  int pingIdleS = 30;                        // idle before lws sends a PING
  int hangupIdleS = 60;                      // idle before lws hangs up
  int maxHeaderBytes = 4096;                 // HTTP header buffer per connection
  std::size_t maxQueuedTextMessages = 256;   // per connection: beyond it errors/acks are dropped
  protocol::Limits limits;
  std::size_t memoryBudgetMb = 4096;         // the scene's volumes must fit in it
  // frames
  int jpegQuality = 85;
  bool jpegSubsample = true;                 // 4:2:0 (else 4:4:4)
  double step = 0.5;                         // full-quality step (voxels of the finest dataset)
  double interactiveStepFactor = 2.0;        // interactive step = step * this
  double interactiveScale = 0.5;             // interactive resolution scale
  int refineDelayMs = 150;
  double animationFps = 30.0;
  int renderThreads = 0;                     // CPU renderer threads (0: all cores)
  // journal (issue 8)
  std::string journalDir;
};

// Parses a config document; throws ConfigError "<json pointer>: <message>".
ServerConfig configFromJson(const nlohmann::json& doc);
ServerConfig loadConfigFile(const std::filesystem::path& path);

// Default users when none are configured, and a random token (128 bits, hex) for every user
// without one; each generated token is printed on `log` (the operator hands them out).
void completeUsers(ServerConfig& c, std::ostream& log);
std::string generateToken();

}  // namespace lensroom::server
