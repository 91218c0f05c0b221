#pragma once
// Helpers shared by all test tiers: where the data is, where failures leave evidence, and the
// rule that a GL test may skip only when no EGL exists at all and never under CI=true.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace lensroom::test {

// The repository root (set by CTest through LENSROOM_SOURCE_DIR, else the working directory).
std::filesystem::path sourceDir();

// ../shared/data/<relative> beside the checkout; empty when it does not exist.
std::filesystem::path sharedData(const std::string& relative);

// Where a failing test writes actual, reference, diff and metrics: <build>/test-artifacts/<name>.
std::filesystem::path artifactDir(const std::string& testName);

// True under CI=true: missing data or EGL must then fail, not skip.
bool inCi();

// The whole file as bytes; empty when it cannot be read.
std::string readFile(const std::filesystem::path& p);

// A port free right now on loopback (the kernel's choice; the caller, or the server it starts,
// binds it a moment later).
int freePort();

}  // namespace lensroom::test

// Skips with `msg`, or fails under CI=true, where every package and file a test needs is there.
#define LENSROOM_SKIP_OR_FAIL_IN_CI(msg)                                   \
  do {                                                                     \
    if (::lensroom::test::inCi()) FAIL() << msg << " (required under CI)"; \
    GTEST_SKIP() << msg;                                                   \
  } while (0)

// Skips (or fails under CI) when ../shared/data/<rel> is missing; sets `var` to its path.
#define LENSROOM_SHARED_DATA_OR_SKIP(var, rel)                                                   \
  const std::filesystem::path var = ::lensroom::test::sharedData(rel);                           \
  do {                                                                                           \
    if (var.empty()) {                                                                           \
      if (::lensroom::test::inCi()) FAIL() << "missing ../shared/data/" << (rel) << " under CI"; \
      GTEST_SKIP() << "../shared/data/" << (rel)                                                 \
                   << " is not here (outside the workplace): test not run";                      \
    }                                                                                            \
  } while (0)
