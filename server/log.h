#pragma once
// The server's one logger (spdlog): every line on stderr (journald, a pod's log) as
//   2026-12-18T01:56:27.036Z info  audit auth peer=127.0.0.1 conn=3 user=sur role=surgeon
//   2026-12-18T01:56:27.412Z warn  lws: Ran out of header data space
// UTC timestamps, a level, the message; libwebsockets' own lines come through it too (lws:).
// Any thread may log.
#include <string>

#include <spdlog/spdlog.h>

namespace lensroom::server {

spdlog::logger& logger();

// trace, debug, info (the default), warn, error, critical, off; false for another name.
bool parseLogLevel(const std::string& name, spdlog::level::level_enum* out);
// The logger's level, and libwebsockets' to match: its errors and warnings always, its notices
// from debug, its info lines from trace.
void setLogLevel(spdlog::level::level_enum level);
// Routes libwebsockets' log lines into the logger (call before its context is made; done by
// setLogLevel and by the server at start).
void logLibwebsockets();

// Tests: where lines go instead of stderr (nullptr: back to stderr).
void setLogSink(spdlog::sink_ptr sink);

}  // namespace lensroom::server
