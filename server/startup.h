#pragma once
// The server's port while the session is being prepared (volumes loading, a journal recovering):
// it opens at once, answers GET /healthz 200 (the process is alive), /readyz 503 with what it is
// doing ("not ready: loading dataset 2 of 3: brain"), and everything else, WebSocket handshakes
// included, 503 "starting". Once the session is ready the listener closes and the RenderServer
// opens the same port (a gap of milliseconds, which probes ride out). Its own service thread; the
// only lws calls are on it.
#include <atomic>
#include <mutex>
#include <string>
#include <thread>

#include "server/config.h"

struct lws;
struct lws_context;

namespace lensroom::server {

class StartupListener {
 public:
  // Listens on the config's address and port (TLS when the config has it); throws
  // std::runtime_error when it cannot.
  explicit StartupListener(const ServerConfig& config);
  ~StartupListener();  // close()
  StartupListener(const StartupListener&) = delete;
  StartupListener& operator=(const StartupListener&) = delete;

  int port() const { return port_; }
  // What /readyz says the server is doing (any thread).
  void setStatus(const std::string& status);
  // Closes the port; returns once it is closed.
  void close();

  // lws entry point (public for the C callback only).
  int onCallback(lws* wsi, int reason, void* user, void* in, std::size_t len);

 private:
  std::string status() const;
  ServerConfig config_;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  lws_context* context_ = nullptr;  // created by the constructor, destroyed by the thread
  mutable std::mutex mutex_;
  std::string status_ = "starting";  // guarded by mutex_
};

}  // namespace lensroom::server
