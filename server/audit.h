#pragma once
// The audit log: one line per connect, authentication, control or lock change, refusal and
// disconnect, written at info through the server's logger (server/log.h), so a line reads
//   2026-12-17T11:38:11.123Z info  audit auth peer=127.0.0.1 conn=3 user=surgeon
// Values are quoted when they hold anything but [A-Za-z0-9._:/@-], and values that came from a
// client are cut short (protocol::quoteClient). Tokens are never written. Any thread may call it.
#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>

namespace lensroom::server {

using AuditField = std::pair<std::string_view, std::string>;
void audit(std::string_view event, std::initializer_list<AuditField> fields);

// The sink (default: the logger); tests read the lines ("audit EVENT k=v ...") through it.
void setAuditSink(void (*sink)(const std::string& line));

}  // namespace lensroom::server
