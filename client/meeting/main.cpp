// lensroom-meeting: the scripted meeting of the headless demo (`lensroom-meeting --help`).
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

#include "client/meeting/meeting.h"
#include "protocol/cli.h"

namespace fs = std::filesystem;
using namespace lensroom;

namespace {

const char* kAbout =
    R"(The headless demo (`./lensroom demo` without a display): starts lensroom-serve on a free loopback
port and runs a scripted meeting through protocol v1. A radiologist and a surgeon join; the
radiologist scrolls a 2D slice and opens a sub-volume with pseudo-chromadepth; the surgeon moves
the lens with the trace on; the radiologist saves sculpt poses and undoes one, takes control of
the surgeon's lens, locks it to depth only and moves it, and the surgeon's refused attempt is
logged; then the radiologist makes the lens a larger box, turns the view about its target and
saves a lossless still of it. The meeting-room screen (the observer) records every view, the
bird's-eye view with every lens's outline drawn as the client draws it.)";

const char* kFooter =
    R"(Writes to the output directory: frames/sNN-VIEW-FRAME.jpg or .png (every frame as received, NN the
step), stills/ (the saved still, captioned), contact-sheet.png (a row per step, a column per view),
summary.json, meeting.log, server.log.

Exit status: 0 when the meeting went as scripted; 1 when a step failed (listed) or the meeting
could not start (the server did not start, a participant could not join); 2 on a bad command line.)";

bool parseSize(const std::string& v, int& w, int& h) {
  char x = 0, extra = 0;
  return std::sscanf(v.c_str(), "%d%c%d%c", &w, &x, &h, &extra) == 3 && x == 'x' && w >= 16 &&
         h >= 16 && w <= 4096 && h <= 4096;
}

}  // namespace

int main(int argc, char** argv) {
  client::meeting::MeetingOptions o;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) o.serveBinary = (self.parent_path() / "lensroom-serve").string();
  std::string size = std::to_string(o.width) + "x" + std::to_string(o.height);

  CLI::App app{kAbout, "lensroom-meeting"};
  cli::addVersion(app);
  app.add_option("--out", o.outDir, "output directory")
      ->check(CLI::Validator(
          [](std::string& v) {
            return v.empty() ? std::string("needs a directory") : std::string();
          },
          "DIR"))
      ->capture_default_str();
  app.add_option("--size", size, "every view's viewport")
      ->check(CLI::Validator(
          [](std::string& v) {
            int w = 0, h = 0;
            return parseSize(v, w, h) ? std::string() : "WxH with sides 16..4096, not " + v;
          },
          "WxH"))
      ->capture_default_str();
  app.add_option("--thumb", o.thumb, "contact sheet thumbnail side")
      ->check(CLI::Range(16, 1024))
      ->capture_default_str();
  app.add_option("--scene", o.scene, "scene for the server (default: its own, scenes/default.json)")
      ->check(CLI::ExistingFile);
  app.add_option("--renderer", o.renderer,
                 "gl or cpu (default: the server's, gl with a cpu fallback)")
      ->check(CLI::IsMember({"gl", "cpu"}));
  app.add_option("--still-codec", o.stillCodec,
                 "the server's full-quality frames: png (lossless), jpeg100 or jpeg")
      ->check(CLI::IsMember({"jpeg", "jpeg100", "png"}))
      ->capture_default_str();
  app.add_option("--serve", o.serveBinary,
                 "the lensroom-serve binary (default: beside this program)");
  app.add_option("--step-timeout", o.stepTimeoutS, "seconds a step may take to settle")
      ->check(CLI::Validator(
          [](std::string& v) {
            char* end = nullptr;
            const double s = std::strtod(v.c_str(), &end);
            const bool ok = end != v.c_str() && *end == '\0' && s > 0 && s < 3600;
            return ok ? std::string() : "seconds in (0, 3600), not " + v;
          },
          "S"))
      ->capture_default_str();
  app.footer(kFooter);
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  parseSize(size, o.width, o.height);
  if (::access(o.serveBinary.c_str(), X_OK) != 0) {
    std::cerr << "lensroom-meeting: cannot run the server " << o.serveBinary << " (--serve PATH)\n";
    return cli::kUsage;
  }
  return client::meeting::runMeeting(o, std::cout);
}
