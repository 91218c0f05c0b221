#pragma once
// A tiny libwebsockets server that plays a Lensroom server the client cannot trust: after the
// client's hello it sends a fixed script of messages (a welcome, frames, whatever a test needs),
// in order, over a real loopback socket. One connection at a time; only the service thread calls
// lws, and the outgoing queue is guarded by mutex_.
#include <libwebsockets.h>

#include <atomic>
#include <cstdint>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace lensroom::test {

// (binary, bytes): a frame, or the UTF-8 text of a JSON message.
using FakeMessage = std::pair<bool, std::vector<std::uint8_t>>;

inline FakeMessage textMessage(const std::string& s) {
  return {false, std::vector<std::uint8_t>(s.begin(), s.end())};
}

class FakeServer {
 public:
  explicit FakeServer(std::vector<FakeMessage> afterHello) : script_(std::move(afterHello)) {
    protocols_[0] = {"lensroom.v1", &FakeServer::callback, 0, 1 << 16, 0, this, 0};
    protocols_[1] = {};
    lws_context_creation_info info{};
    info.port = 0;
    info.protocols = protocols_;
    info.user = this;
    info.options = LWS_SERVER_OPTION_VALIDATE_UTF8;
    lws_set_log_level(LLL_ERR, nullptr);
    context_ = lws_create_context(&info);
    if (!context_) return;
    port_ = lws_get_vhost_listen_port(lws_get_vhost_by_name(context_, "default"));
    thread_ = std::thread([this] {
      while (!stop_) lws_service(context_, 0);
    });
  }
  ~FakeServer() {
    stop_ = true;
    if (context_) {
      lws_cancel_service(context_);
      if (thread_.joinable()) thread_.join();
      lws_context_destroy(context_);
    }
  }
  FakeServer(const FakeServer&) = delete;
  FakeServer& operator=(const FakeServer&) = delete;
  int port() const { return port_; }
  int hellos() const { return hellos_; }

 private:
  static int callback(lws* wsi, lws_callback_reasons reason, void* /*user*/, void* in,
                      std::size_t len) {
    auto* self = static_cast<FakeServer*>(lws_context_user(lws_get_context(wsi)));
    return self ? self->on(wsi, reason, in, len) : 0;
  }
  int on(lws* wsi, lws_callback_reasons reason, void* in, std::size_t len) {
    switch (reason) {
      case LWS_CALLBACK_RECEIVE: {
        rx_.append(static_cast<const char*>(in), len);
        if (!lws_is_final_fragment(wsi) || lws_remaining_packet_payload(wsi) > 0) return 0;
        const nlohmann::json j = nlohmann::json::parse(rx_, nullptr, false);
        rx_.clear();
        if (j.is_object() && j.value("type", "") == "hello") {
          ++hellos_;
          std::lock_guard<std::mutex> lock(mutex_);
          for (const auto& m : script_) out_.push_back(m);
          lws_callback_on_writable(wsi);
        }
        return 0;
      }
      case LWS_CALLBACK_SERVER_WRITEABLE: {
        FakeMessage m;
        bool more = false;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          if (out_.empty()) return 0;
          m = std::move(out_.front());
          out_.pop_front();
          more = !out_.empty();
        }
        std::vector<unsigned char> buf(LWS_PRE + m.second.size());
        std::memcpy(buf.data() + LWS_PRE, m.second.data(), m.second.size());
        if (lws_write(wsi, buf.data() + LWS_PRE, m.second.size(),
                      m.first ? LWS_WRITE_BINARY : LWS_WRITE_TEXT) < 0)
          return -1;
        if (more) lws_callback_on_writable(wsi);
        return 0;
      }
      default:
        return 0;
    }
  }

  std::vector<FakeMessage> script_;
  lws_protocols protocols_[2];
  lws_context* context_ = nullptr;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  int port_ = 0;
  std::atomic<int> hellos_{0};
  std::string rx_;  // service thread only
  std::mutex mutex_;
  std::deque<FakeMessage> out_;  // guarded by mutex_
};

}  // namespace lensroom::test
