#pragma once
// The client's side of protocol v1 (protocol/README.md): connects (and reconnects with backoff),
// says hello with the token, restores its subscription and viewports after every welcome, keeps
// the newest welcome and state, decodes frames per view, and measures input-to-frame latency from
// the input sequence number that frame headers echo.
//
// Threading: one thread (the window's) calls everything; only the connection attempt runs on a
// helper thread (std::async), so a slow or refused connect never freezes the window.
// Bad server input never throws: a text message is checked whole before any of it is kept (its
// nesting while parsing, then the type of every member the client reads); a bad one is logged,
// shown as the last error and counted. A frame that fails to parse or decode is dropped and
// counted.
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/jpeg_decoder.h"
#include "client/ws_connection.h"
#include "protocol/frame_header.h"

namespace lensroom::client {

struct ServerUrl {
  bool tls = false;
  std::string host;
  int port = 8610;
  std::string path = "/";
};
// ws://host[:port][/path] or wss://...; an IPv6 address in brackets (ws://[::1]:8610/), kept
// without them in `host`. Nothing (and *why) otherwise.
std::optional<ServerUrl> parseServerUrl(const std::string& url, std::string* why = nullptr);

using Clock = std::chrono::steady_clock;

struct SessionOptions {
  ServerUrl url;
  std::string token;
  std::string name;                        // optional display name sent in hello
  std::string caFile;                      // wss: trust this CA/certificate (PEM); "": system store
  std::vector<std::string> views{"self"};  // the subscription ("self", "birdseye", user ids)
  std::chrono::milliseconds connectTimeout{5000};
  std::chrono::milliseconds backoffInitial{250};  // doubles after each failed attempt ...
  std::chrono::milliseconds backoffMax{8000};     // ... up to this
  std::function<void(const std::string&)> log;    // default: stderr
};

struct ViewFrame {
  protocol::FrameHeader header;
  DecodedImage image;
  Clock::time_point received;
  std::uint64_t count = 0;               // frames of this view received so far
  std::deque<Clock::time_point> recent;  // receive times within the last second (fps)
};

enum class Link {
  Connecting,      // a connection attempt is running
  Authenticating,  // connected, hello sent, no welcome yet
  Connected,       // welcome received
  Waiting,         // disconnected, next attempt after the backoff
  Refused,         // the server refused the token or version: no more attempts
};

// A text message from the server, parsed (nesting limited to 64 levels) and checked member by
// member for everything the client reads of it (welcome, state, error); throws
// std::runtime_error or JsonPathError naming what was wrong. `type` is set as soon as it is known.
nlohmann::json checkServerMessage(const std::string& text, std::string* type);

class ClientSession {
 public:
  explicit ClientSession(SessionOptions options);
  ~ClientSession();
  ClientSession(const ClientSession&) = delete;
  ClientSession& operator=(const ClientSession&) = delete;

  // Starts or retries the connection as due and handles everything received. Never blocks for
  // longer than `wait` (0: not at all).
  void poll(std::chrono::milliseconds wait = std::chrono::milliseconds(0));

  // Adds a fresh "seq" and sends; returns the seq, or -1 when not connected (the input is dropped:
  // replaying stale input after a reconnect would surprise the user).
  std::int64_t send(nlohmann::json message);
  // Replaces the subscription (sent now when connected, and after every welcome).
  void setSubscription(std::vector<std::string> views);
  const std::vector<std::string>& subscription() const { return options_.views; }
  // Sets a view's viewport (sent now when connected, and after every welcome); "self" by default.
  void setViewport(const std::string& view, int width, int height);

  Link link() const { return link_; }
  std::string linkText() const;
  bool hasWelcome() const { return !welcome_.is_null(); }
  const nlohmann::json& welcome() const { return welcome_; }
  const nlohmann::json& state() const { return state_; }
  std::string selfId() const;
  // View ids of the welcome: "self" is this user's own view, "birdseye" view 0, else a user id.
  std::optional<std::uint32_t> viewId(const std::string& name) const;
  std::string viewName(std::uint32_t id) const;
  const ViewFrame* frame(std::uint32_t viewId) const;
  // Frames of `viewId` received in the last second.
  double fps(std::uint32_t viewId) const;

  std::uint64_t framesReceived() const { return framesReceived_; }
  std::uint64_t decodeFailures() const { return decodeFailures_; }
  std::uint64_t connects() const { return connects_; }  // welcomes received
  double latencyMs() const { return latencyMs_; }       // the last measured; -1 before any
  std::int64_t lastSeqSent() const { return seq_ - 1; }
  // The last `stored` answer (store_view): "stored VIEW in the PACS (SOP instance UID)".
  const std::string& lastStored() const { return lastStored_; }
  Clock::time_point lastStoredAt() const { return lastStoredAt_; }
  // The newest server error ("code: message") and when it came.
  const std::string& lastError() const { return lastError_; }
  Clock::time_point lastErrorAt() const { return lastErrorAt_; }
  std::uint64_t errorsReceived() const { return errorsReceived_; }
  // Server messages ignored because they failed the client's checks (not JSON, nested too deep,
  // a member missing or of the wrong type); each is logged and shown as the last error.
  std::uint64_t badMessages() const { return badMessages_; }

 private:
  void startConnect();
  void onMessage(const WsMessage& m);
  void onText(const std::string& text);
  void onFrame(const std::vector<std::uint8_t>& data);
  void onWelcome(const nlohmann::json& w);
  void badMessage(const std::string& why);
  void disconnected(const std::string& why);
  void sendRaw(const nlohmann::json& j);
  void log(const std::string& s) const;

  SessionOptions options_;
  std::unique_ptr<WsConnection> conn_;
  std::future<std::unique_ptr<WsConnection>> pending_;
  std::shared_ptr<std::string> pendingError_;
  Link link_ = Link::Waiting;
  Clock::time_point nextAttempt_{};
  int failures_ = 0;
  std::string linkWhy_;

  nlohmann::json welcome_, state_;
  std::map<std::string, std::pair<int, int>> viewports_;
  std::map<std::uint32_t, ViewFrame> frames_;
  JpegDecoder decoder_;
  std::int64_t seq_ = 1;
  std::string lastStored_;
  Clock::time_point lastStoredAt_{};
  std::map<std::int64_t, Clock::time_point> sentAt_;  // seq -> when sent (bounded)
  std::int64_t latencySeq_ = -1;
  double latencyMs_ = -1;
  std::uint64_t framesReceived_ = 0, decodeFailures_ = 0, connects_ = 0, errorsReceived_ = 0,
                badMessages_ = 0;
  std::string lastError_;
  Clock::time_point lastErrorAt_{};
};

}  // namespace lensroom::client
