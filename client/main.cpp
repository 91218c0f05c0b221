// lensroom-client: a specialist's window or the meeting-room screen (`./lensroom client --help`).
#include <iostream>
#include <string>
#include <vector>

#include "client/app.h"
#include "protocol/cli.h"

int main(int argc, char** argv) {
  using namespace lensroom;
  using namespace lensroom::client;
  const ParsedArgs p = parseClientArgs(std::vector<std::string>(argv + 1, argv + argc));
  if (p.version) {
    std::cout << cli::versionLine("lensroom-client") << "\n";
    return cli::kOk;
  }
  if (p.help) {
    std::cout << clientUsage();
    return cli::kOk;
  }
  if (!p.options) {
    std::cerr << "lensroom-client: " << p.error << "\nRun with --help for more information.\n";
    return cli::kUsage;
  }
  return runClient(*p.options);
}
