#pragma once
// The command line every Lensroom program shares (README "Command line"): CLI11, -h/--help and
// --version, and one table of exit codes. A program names its CLI::App after itself, calls
// addVersion(), adds its options and returns at once when parse() gives a code:
//
//   CLI::App app{"What it does", "lensroom-NAME"};
//   cli::addVersion(app);
//   app.add_option(...);
//   if (const auto rc = cli::parse(app, argc, argv)) return *rc;
#include <CLI/CLI.hpp>

#include <iostream>
#include <optional>
#include <string>

#include "protocol/version.h"

namespace lensroom::cli {

// Exit codes, the same in every program.
inline constexpr int kOk = 0;       // success; --help and --version too
inline constexpr int kFailure = 1;  // it ran and something failed (it says what)
inline constexpr int kUsage =
    2;  // the command line cannot be run: unknown option, missing or bad value
inline constexpr int kPartial =
    3;  // lensroom-replay: a torn or corrupt journal tail, all before it replayed

// "lensroom-serve 0.1.0 (protocol 1)": the program and the project version.
inline std::string versionLine(const std::string& program) {
  return program + " " + std::string(protocol::projectVersion()) + " (protocol " +
         std::to_string(protocol::kProtocolVersion) + ")";
}

// --version prints versionLine(app's name) and exits with kOk.
inline void addVersion(CLI::App& app) {
  app.set_version_flag("--version", versionLine(app.get_name()),
                       "print the program and project version and exit");
}

// Parses the command line. Nothing when the program goes on; else the code to exit with: kOk after
// --help or --version (printed to stdout), kUsage after a bad command line (the error, prefixed
// with the program's name, and a pointer to --help on stderr).
inline std::optional<int> parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) {  // --help, --version
      app.exit(e);
      return kOk;
    }
    std::cerr << app.get_name() << ": " << e.what() << "\nRun with --help for more information.\n";
    return kUsage;
  }
  return std::nullopt;
}

}  // namespace lensroom::cli
