#pragma once
// A WebSocket client connection to a Lensroom server (libwebsockets), for the GLFW client and the
// server's tests: send text messages, receive text and binary messages, from any thread.
//
// Threading: each connection runs its own lws context on its own service thread, the only thread
// that calls lws (other threads call lws_cancel_service only). send*() and receive() may be called
// from any thread; the queues between them are guarded by one mutex.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

struct lws;
struct lws_context;

namespace lensroom::client {

struct WsMessage {
  bool binary = false;
  std::vector<std::uint8_t> data;
  std::string text() const { return std::string(data.begin(), data.end()); }
};

struct WsOptions {
  std::string host = "127.0.0.1";
  int port = 8610;
  std::string path = "/";
  std::string subprotocol = "lensroom.v1";
  bool tls = false;
  // With tls: trust the CA or self-signed certificate in this PEM file instead of the system's
  // store (the server's certificate must also name `host`). Empty: the system's store.
  std::string caFile;
  std::size_t maxMessageBytes = 64 << 20;  // larger incoming messages close the connection
  std::size_t maxInbox = 4096;             // received and not yet taken; oldest dropped beyond
};

class WsConnection {
 public:
  // Connects and waits for the handshake; nothing (and *error) on failure or timeout.
  static std::unique_ptr<WsConnection> connect(const WsOptions& options,
                                               std::chrono::milliseconds timeout,
                                               std::string* error = nullptr);
  ~WsConnection();
  WsConnection(const WsConnection&) = delete;
  WsConnection& operator=(const WsConnection&) = delete;

  // Queues a message; false once the connection is closed.
  bool sendText(const std::string& text);
  bool sendBinary(const std::vector<std::uint8_t>& data);
  // The next received message, waiting up to `timeout`; nothing on timeout or when closed and
  // drained.
  std::optional<WsMessage> receive(std::chrono::milliseconds timeout);
  bool open() const;
  // The close status the server sent (0 until closed; 1006 when the connection dropped).
  int closeCode() const;
  std::uint64_t droppedMessages() const;
  void close();

  // lws entry point (public for the C callback only).
  int onCallback(lws* wsi, int reason, void* in, std::size_t len);

 private:
  WsConnection() = default;
  void serviceMain();

  WsOptions options_;
  lws_context* context_ = nullptr;  // created by connect(), destroyed by the service thread's end
  lws* wsi_ = nullptr;              // service thread only
  std::thread thread_;
  bool stop_ = false;  // guarded by mutex_

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool established_ = false;      // guarded by mutex_
  bool closed_ = false;           // guarded by mutex_
  std::string hostHeader_;        // set before the service thread starts
  std::string connectError_;      // guarded by mutex_
  int closeCode_ = 0;             // guarded by mutex_
  std::deque<WsMessage> outbox_;  // guarded by mutex_
  std::deque<WsMessage> inbox_;   // guarded by mutex_
  std::uint64_t dropped_ = 0;     // guarded by mutex_
  std::vector<std::uint8_t> rx_;  // service thread only
  bool rxBinary_ = false;         // service thread only
  bool certRejected_ = false;     // service thread only: TLS verification failed
};

}  // namespace lensroom::client
