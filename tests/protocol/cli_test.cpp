// The command line every program shares (protocol/cli.h, README "Command line"): cli::parse's exit
// codes, then every built program (build/<preset>/bin/lensroom-*) answering --help and --version
// with exit 0 and text, and an unknown option with the usage code, without starting its work.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "protocol/cli.h"

namespace lensroom::cli {
namespace {

namespace fs = std::filesystem;

// Parses args (argv[0] included) on a fresh app with one required positional and one option.
struct Parsed {
  std::optional<int> rc;
  std::string out;
};
Parsed parseArgs(std::vector<std::string> args) {
  CLI::App app{"a test program", "lensroom-test"};
  addVersion(app);
  std::string file;
  int n = 0;
  app.add_option("FILE", file, "a file")->required();
  app.add_option("--n", n, "a number")->check(CLI::Range(1, 10));
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  Parsed p;
  p.rc = parse(app, static_cast<int>(argv.size()), argv.data());
  p.out = testing::internal::GetCapturedStdout();
  p.out += testing::internal::GetCapturedStderr();
  return p;
}

TEST(Cli, ParseGivesTheSharedExitCodes) {
  EXPECT_EQ(parseArgs({"x", "f", "--n", "3"}).rc, std::nullopt);

  Parsed p = parseArgs({"x", "--help"});
  EXPECT_EQ(p.rc, kOk);
  EXPECT_NE(p.out.find("a test program"), std::string::npos) << p.out;
  EXPECT_NE(p.out.find("--version"), std::string::npos) << p.out;
  EXPECT_EQ(parseArgs({"x", "-h"}).rc, kOk);

  p = parseArgs({"x", "--version"});
  EXPECT_EQ(p.rc, kOk);
  EXPECT_EQ(p.out, versionLine("lensroom-test") + "\n");
  EXPECT_NE(p.out.find(std::string(protocol::projectVersion())), std::string::npos) << p.out;

  for (const auto& bad : std::vector<std::vector<std::string>>{{"x"},
                                                               {"x", "f", "--bogus"},
                                                               {"x", "f", "--n"},
                                                               {"x", "f", "--n", "11"},
                                                               {"x", "f", "--n", "a"},
                                                               {"x", "f", "g"}}) {
    p = parseArgs(bad);
    EXPECT_EQ(p.rc, kUsage) << bad.size();
    EXPECT_EQ(p.out.rfind("lensroom-test: ", 0), 0u) << p.out;
  }
}

fs::path binDir() {
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin";
}

struct Output {
  int rc = -1;
  std::string out;
};
Output run(const fs::path& program, const std::string& arg) {
  // A program that started its work instead of answering is stopped after 60 s (and fails).
  const std::string cmd = "timeout 60 '" + program.string() + "' " + arg + " 2>&1 </dev/null";
  Output r;
  FILE* f = ::popen(cmd.c_str(), "r");
  if (f == nullptr) return r;
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) r.out.append(buf.data(), n);
  const int status = ::pclose(f);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// The programs of this build; libFuzzer's own executables (the fuzz preset) take libFuzzer's flags.
std::vector<fs::path> programs() {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(binDir(), ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.rfind("lensroom-", 0) == 0 &&
        name.rfind("lensroom-fuzz-", 0) != 0) {
      out.push_back(e.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Cli, EveryProgramAnswersHelpAndVersion) {
  const std::vector<fs::path> progs = programs();
  std::set<std::string> names;
  for (const fs::path& p : progs) names.insert(p.filename().string());
  for (const char* required :
       {"lensroom-serve", "lensroom-replay", "lensroom-client", "lensroom-meeting"}) {
    EXPECT_TRUE(names.count(required)) << required << " not in " << binDir();
  }
  for (const fs::path& p : progs) {
    const std::string name = p.filename().string();
    SCOPED_TRACE(name);
    const Output help = run(p, "--help");
    EXPECT_EQ(help.rc, kOk) << help.out;
    EXPECT_NE(help.out.find("sage"), std::string::npos) << help.out;  // Usage: / usage:
    EXPECT_NE(help.out.find("--version"), std::string::npos) << help.out;
    const Output version = run(p, "--version");
    EXPECT_EQ(version.rc, kOk) << version.out;
    EXPECT_EQ(version.out, versionLine(name) + "\n");
    const Output bad = run(p, "--no-such-option");
    EXPECT_EQ(bad.rc, kUsage) << bad.out;
    EXPECT_FALSE(bad.out.empty());
  }
}

}  // namespace
}  // namespace lensroom::cli
