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
#include "renderer/core/io/load.h"
#include "server/authority.h"
#include "server/session.h"

namespace lensroom::server {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct UserConfig {
  std::string id;
  std::string name;
  std::string role;
  std::string token;  // empty (and no tokenSha256): generated at start and printed
  std::string tokenSha256 =
      {};  // "token_sha256": lowercase hex SHA-256 of the token, instead of it
};

// "dicomweb": PACS access for dicomweb:// datasets and store_view (docs/dicomweb.md).
struct DicomwebConfig {
  std::vector<DicomwebCredential> credentials;  // secrets: never printed or logged
  std::string storeUrl;  // where store_view sends; empty: the stored study's own dicomweb:// URL
  std::string seriesDescription = "Lensroom views";
  double connectTimeoutS = 10.0, timeoutS = 600.0;
};

struct ServerConfig {
  // listen
  std::string listenAddress = "127.0.0.1";
  int port = 8610;              // 0: any free port (tests)
  std::string tlsCert, tlsKey;  // both or neither; none: plain WebSocket
  // Empty: with the viewer served, a browser's Origin must be the server's own (server/web.h
  // originAllowed); without it, any Origin (or none) is accepted.
  std::vector<std::string> allowedOrigins;
  // "patient_info_roles": the roles whose welcome carries the patient, study and series of the
  // datasets (DICOM attributes); the others never receive them.
  std::vector<std::string> patientInfoRoles{"radiologist", "surgeon", "observer"};
  bool webViewer = true;
  DicomwebConfig dicomweb;  // "web_viewer": serve the browser viewer (web/) at / on this port
  // session
  std::string scene;              // scene file; "" = scenes/default.json or built-in
  std::vector<UserConfig> users;  // empty: radiologist, surgeon, observer, tokens generated
  std::string renderer = "gl";    // gl | cpu (gl falls back to cpu when EGL fails)
  // "authority": rules replacing the default rule of the same (actor, action, target) or added
  // to the table (AuthorityTable::withOverrides).
  std::vector<Rule> authorityRules;
  // limits
  std::size_t maxMessageBytes = 64 * 1024;  // larger messages close the connection with 1009
  double rateMessagesPerS = 200.0;          // per connection, token bucket
  double rateBurst = 100.0;
  int authTimeoutS = 5;                     // hello must arrive within this
  int pingIdleS = 30;                       // idle before lws sends a PING
  int hangupIdleS = 60;                     // idle before lws hangs up
  int maxHeaderBytes = 4096;                // HTTP header buffer per connection
  std::size_t maxQueuedTextMessages = 256;  // per connection: beyond it errors/acks are dropped
  protocol::Limits limits;
  SessionLimits sessionLimits;                   // per-user costs and the control grace
  std::size_t maxUnauthenticated = 32;           // connections that have not sent hello yet, in all
  std::size_t maxUnauthenticatedPerAddress = 8;  // ... from one peer address
  std::size_t memoryBudgetMb = 4096;             // the scene's volumes must fit in it
  // frames
  int jpegQuality = 85;
  bool jpegSubsample = true;  // 4:2:0 (else 4:4:4)
  // "still_codec": how full-quality frames (flag bit 0) are encoded; interactive frames and
  // previews stay JPEG at jpegQuality. Jpeg: the same settings as interactive frames; Jpeg100:
  // quality 100, 4:4:4; Png: lossless, the renderer's exact pixels (for diagnostic reading).
  enum class StillCodec { Jpeg, Jpeg100, Png };
  StillCodec stillCodec = StillCodec::Jpeg;
  double step = 0.5;                   // full-quality step (voxels of the finest dataset)
  double interactiveStepFactor = 2.0;  // interactive step = step * this
  double interactiveScale = 0.5;       // interactive resolution scale
  int refineDelayMs = 150;
  double animationFps = 30.0;
  int renderThreads = 0;  // CPU renderer threads (0: all cores)
  // GL: a view whose shader variant (or a texture of it) is not built yet is drawn by the CPU
  // reference (interactive quality, on the preview thread) while a builder thread makes it; no view
  // waits for another's compile.
  bool backgroundBuilds = true;
  // The driver's shader cache (Mesa's MESA_SHADER_CACHE_DIR, NVIDIA's __GL_SHADER_DISK_CACHE_PATH)
  // in this directory, so that a restarted server compiles nothing it compiled before; "": the
  // driver's default (Mesa: ~/.cache/mesa_shader_cache). Takes effect before the first GL context.
  std::string shaderCacheDir;
  // journal (docs/journal-format.md)
  std::string journalDir;
  int journalRetainSegments = 2;  // journal segments kept after a snapshot (>= 1)
};

// Parses a config document; throws ConfigError "<json pointer>: <message>".
ServerConfig configFromJson(const nlohmann::json& doc);
ServerConfig loadConfigFile(const std::filesystem::path& path);
// "jpeg", "jpeg100", "png", and back (false for another name).
const char* stillCodecName(ServerConfig::StillCodec c);
bool parseStillCodec(const std::string& name, ServerConfig::StillCodec* out);

// Default users when none are configured, and a generated token (server/token.h) for every user
// without a token or a token hash; each generated token is printed on `log` (the operator hands
// them out). Configured tokens are never printed.
void completeUsers(ServerConfig& c, std::ostream& log);
// The session's users for a completed config (token or token digest each).
std::vector<SessionUser> sessionUsers(const ServerConfig& c);

}  // namespace lensroom::server
