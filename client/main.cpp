// lensroom-client: a specialist's window or the meeting-room screen (`./lensroom client --help`).
#include <iostream>
#include <string>
#include <vector>

#include "client/app.h"

int main(int argc, char** argv) {
  using namespace lensroom::client;
  const ParsedArgs p = parseClientArgs(std::vector<std::string>(argv + 1, argv + argc));
  if (p.help) {
    std::cout << clientUsage();
    return 0;
  }
  if (!p.options) {
    std::cerr << "lensroom-client: " << p.error << "\n\n" << clientUsage();
    return 2;
  }
  return runClient(*p.options);
}
