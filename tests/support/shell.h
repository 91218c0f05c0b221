#pragma once
// Shell helpers for the tests that use system tools: a command's output, and a throwaway TLS
// certificate made with the openssl command.
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace lensroom::test {

// Runs a shell command, returning its stdout and stderr together (and the exit status).
inline std::string runCommand(const std::string& cmd, int* status = nullptr) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return "popen failed";
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int st = ::pclose(p);
  if (status) *status = st;
  return out;
}

struct CertPair {
  std::filesystem::path cert, key;
};

// A self-signed P-256 certificate for 127.0.0.1 and localhost, valid two days.
inline CertPair makeCert(const std::filesystem::path& dir, const std::string& name) {
  CertPair c{dir / (name + "-cert.pem"), dir / (name + "-key.pem")};
  int st = -1;
  const std::string out = runCommand(
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2"
      " -subj /CN=localhost -addext subjectAltName=IP:127.0.0.1,DNS:localhost"
      " -keyout " +
          c.key.string() + " -out " + c.cert.string(),
      &st);
  EXPECT_EQ(st, 0) << out;
  return c;
}

}  // namespace lensroom::test
