#include "server/log.h"

#include <mutex>

#include <libwebsockets.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_sinks.h>

namespace lensroom::server {

namespace {

constexpr const char* kPattern = "%Y-%m-%dT%H:%M:%S.%eZ %-5l %v";

std::shared_ptr<spdlog::logger> make(spdlog::sink_ptr sink) {
  auto l = std::make_shared<spdlog::logger>("lensroom", std::move(sink));
  l->set_formatter(
      std::make_unique<spdlog::pattern_formatter>(kPattern, spdlog::pattern_time_type::utc));
  l->flush_on(spdlog::level::trace);  // every line at once: journald and tests read as it comes
  return l;
}

std::mutex gMutex;
std::shared_ptr<spdlog::logger> gLogger;                 // guarded by gMutex
spdlog::level::level_enum gLevel = spdlog::level::info;  // guarded by gMutex

std::shared_ptr<spdlog::logger> current() {
  std::lock_guard<std::mutex> lock(gMutex);
  if (!gLogger) {
    gLogger = make(std::make_shared<spdlog::sinks::stderr_sink_mt>());
    gLogger->set_level(gLevel);
  }
  return gLogger;
}

void lwsEmit(int level, const char* line) {
  std::string s = line ? line : "";
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  const auto l = level & LLL_ERR      ? spdlog::level::err
                 : level & LLL_WARN   ? spdlog::level::warn
                 : level & LLL_NOTICE ? spdlog::level::debug
                                      : spdlog::level::trace;
  current()->log(l, "lws: {}", s);
}

int lwsMask(spdlog::level::level_enum level) {
  int mask = LLL_ERR | LLL_WARN;
  if (level <= spdlog::level::debug) mask |= LLL_NOTICE;
  if (level <= spdlog::level::trace) mask |= LLL_INFO;
  return mask;
}

}  // namespace

spdlog::logger& logger() {
  // The shared_ptr keeps the logger alive while a line is written, even if a test swaps sinks.
  thread_local std::shared_ptr<spdlog::logger> held;
  held = current();
  return *held;
}

bool parseLogLevel(const std::string& name, spdlog::level::level_enum* out) {
  for (auto l :
       {spdlog::level::trace, spdlog::level::debug, spdlog::level::info, spdlog::level::warn,
        spdlog::level::err, spdlog::level::critical, spdlog::level::off}) {
    const auto v = spdlog::level::to_string_view(l);
    if (name == std::string(v.data(), v.size()) ||
        (l == spdlog::level::warn && name == "warning") ||
        (l == spdlog::level::err && name == "error")) {
      *out = l;
      return true;
    }
  }
  return false;
}

void setLogLevel(spdlog::level::level_enum level) {
  {
    std::lock_guard<std::mutex> lock(gMutex);
    gLevel = level;
    if (gLogger) gLogger->set_level(level);
  }
  logLibwebsockets();
}

void logLibwebsockets() {
  spdlog::level::level_enum level;
  {
    std::lock_guard<std::mutex> lock(gMutex);
    level = gLevel;
  }
  lws_set_log_level(lwsMask(level), lwsEmit);
}

void setLogSink(spdlog::sink_ptr sink) {
  std::lock_guard<std::mutex> lock(gMutex);
  gLogger = sink ? make(std::move(sink)) : nullptr;
  if (gLogger) gLogger->set_level(gLevel);
}

}  // namespace lensroom::server
