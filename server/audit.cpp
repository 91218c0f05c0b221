#include "server/audit.h"

#include <chrono>
#include <ctime>
#include <iostream>
#include <mutex>

#include <fmt/format.h>

namespace lensroom::server {

namespace {

std::mutex gMutex;
void (*gSink)(const std::string&) = nullptr;

bool plain(std::string_view v) {
  if (v.empty()) return false;
  for (const char c : v) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == ':' || c == '/' || c == '@' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string quoted(std::string_view v) {
  if (plain(v)) return std::string(v);
  std::string out = "\"";
  for (const char c : v) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\x{:02x}", static_cast<unsigned char>(c));
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string utcNow() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t s = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&s, &tm);
  return fmt::format("{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:03}Z", tm.tm_year + 1900, tm.tm_mon + 1,
                     tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
}

}  // namespace

void audit(std::string_view event, std::initializer_list<AuditField> fields) {
  std::string line = "audit " + utcNow() + " " + std::string(event);
  for (const auto& [key, value] : fields) {
    line += " ";
    line += key;
    line += "=";
    line += quoted(value);
  }
  std::lock_guard<std::mutex> lock(gMutex);
  if (gSink != nullptr) {
    gSink(line);
  } else {
    std::cerr << line << "\n";
  }
}

void setAuditSink(void (*sink)(const std::string& line)) {
  std::lock_guard<std::mutex> lock(gMutex);
  gSink = sink;
}

}  // namespace lensroom::server
