#include "server/audit.h"

#include "server/log.h"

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

}  // namespace

void audit(std::string_view event, std::initializer_list<AuditField> fields) {
  std::string line = "audit " + std::string(event);
  for (const auto& [key, value] : fields) {
    line += " ";
    line += key;
    line += "=";
    line += quoted(value);
  }
  {
    std::lock_guard<std::mutex> lock(gMutex);
    if (gSink != nullptr) {
      gSink(line);
      return;
    }
  }
  logger().info(line);
}

void setAuditSink(void (*sink)(const std::string& line)) {
  std::lock_guard<std::mutex> lock(gMutex);
  gSink = sink;
}

}  // namespace lensroom::server
