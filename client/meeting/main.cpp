// lensroom-meeting: the scripted meeting of the headless demo (`lensroom-meeting --help`).
#include <iostream>

#include "client/meeting/meeting.h"

int main(int argc, char** argv) {
  using namespace lensroom::client::meeting;
  const MeetingArgs args = parseMeetingArgs(argc, argv);
  if (args.help) {
    std::cout << meetingUsage();
    return 0;
  }
  if (!args.error.empty()) {
    std::cerr << "lensroom-meeting: " << args.error << "\n\n" << meetingUsage();
    return 2;
  }
  return runMeeting(args.options, std::cout);
}
