// lensroom-client: a specialist's window or the meeting-room screen (`./lensroom client --help`).
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "client/app.h"
#include "protocol/cli.h"

int main(int argc, char** argv) {
  using namespace lensroom;
  using namespace lensroom::client;
  // The options are parsed by parseClientArgs (client/app.cpp, unit-tested there); --version is
  // the shared one (protocol/cli.h).
  for (int i = 1; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--version") {
      std::cout << cli::versionLine("lensroom-client") << "\n";
      return cli::kOk;
    }
  }
  const ParsedArgs p = parseClientArgs(std::vector<std::string>(argv + 1, argv + argc));
  if (p.help) {
    std::cout << clientUsage();
    return cli::kOk;
  }
  if (!p.options) {
    std::cerr << "lensroom-client: " << p.error << "\n\n" << clientUsage();
    return cli::kUsage;
  }
  return runClient(*p.options);
}
