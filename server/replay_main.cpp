// lensroom-replay: re-runs a session journal and writes the frames each view would show
// (`./lensroom replay --help`, README "Journal and replay").
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "protocol/cli.h"
#include "protocol/messages.h"
#include "renderer/core/image.h"
#include "renderer/core/io/image_file.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/replay.h"

namespace fs = std::filesystem;
using namespace lensroom;

namespace {

const char* kAbout =
    R"(Re-runs a session journal (docs/journal-format.md) on its own session clock and writes, per view,
the full-quality frames it would show: one after every record that changed the view, one at
every --at time, and one every --every-ms of session time. Two replays give identical images.)";

const char* kFooter =
    R"(Exit status: 0; 1 on an error (it names the record); 2 on a bad command line; 3 when the journal
has a torn or corrupt tail (every record before it is replayed and its frames written; the
message names the record).)";

}  // namespace

int main(int argc, char** argv) {
  std::string journal, outDir, rendererName = "cpu";
  server::ReplayOptions opt;
  double everyMs = 0, step = 0;
  bool noRecordFrames = false;
  CLI::App app{kAbout, "lensroom-replay"};
  cli::addVersion(app);
  app.add_option("JOURNAL", journal,
                 "a journal segment (journal.lrj, journal.N.lrj) or a journal_dir: its retained "
                 "segments in "
                 "order; without journal.lrj the replay starts from the first retained segment's "
                 "checkpoint")
      ->required();
  app.add_option("--out", outDir,
                 "where to write VIEW-NNNNN.png, frames.json (view, time, record, file) and "
                 "state.json (the "
                 "session's state message after the last record)")
      ->required();
  app.add_option("--views", opt.views, "birdseye and/or user ids (default: every view)")
      ->delimiter(',')
      ->allow_extra_args(false);
  app.add_option("--at", opt.at,
                 "session times in microseconds (the header of a live frame carries one)")
      ->delimiter(',')
      ->allow_extra_args(false);
  CLI::Option* every =
      app.add_option("--every-ms", everyMs, "also a frame every N ms of session time")
          ->check(CLI::PositiveNumber);
  app.add_flag("--no-record-frames", noRecordFrames, "only the --at / --every-ms frames");
  CLI::Option* stepOption =
      app.add_option("--step", step, "ray step in voxels (default: the journal's render.step)")
          ->check(CLI::PositiveNumber);
  app.add_option("--renderer", rendererName, "cpu (the reference) or gl")
      ->check(CLI::IsMember({"cpu", "gl"}))
      ->capture_default_str();
  app.footer(kFooter);
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  if (every->count() > 0) {
    opt.everyUs = static_cast<TimeUs>(everyMs * 1000.0);
    if (opt.everyUs <= 0) {
      std::cerr << "lensroom-replay: --every-ms must be at least 0.001\n";
      return cli::kUsage;
    }
  }
  if (stepOption->count() > 0) opt.step = step;
  opt.everyRecord = !noRecordFrames;
  if (rendererName == "gl")
    opt.renderer = [] { return std::unique_ptr<Renderer>(gl::GlRaycaster::createWithContext()); };
  try {
    const server::ReplayResult r = server::replayJournal(journal, opt);
    fs::create_directories(outDir);
    // Names come from the journal (view names are user ids): whatever it says, nothing is written
    // outside the out directory.
    const fs::path out = fs::canonical(outDir);
    auto inside = [&](const std::string& file) {
      const fs::path p = fs::weakly_canonical(out / file);
      if (file.empty() || file.find('/') != std::string::npos || file == "." || file == ".." ||
          p.parent_path() != out) {
        throw std::runtime_error("the journal names an output file " + protocol::quoteClient(file) +
                                 " outside " + out.string() + "; nothing written there");
      }
      return p;
    };
    nlohmann::json index = nlohmann::json::array();
    std::map<std::string, int> counts;
    for (const auto& f : r.frames) {
      char name[64];
      std::snprintf(name, sizeof name, "-%05d.png", counts[f.viewName]++);
      const std::string file = f.viewName + name;
      writeImage(inside(file), f.image);
      index.push_back({{"view", f.viewName},
                       {"view_id", f.view},
                       {"time_us", f.timeUs},
                       {"after_record", f.afterRecord},
                       {"file", file}});
    }
    std::ofstream(inside("frames.json")) << index.dump(1) << "\n";
    std::ofstream(inside("state.json")) << r.session->stateJson(r.endUs).dump(1) << "\n";
    std::cout << "replayed " << r.records << " inputs (" << r.header.users.size()
              << " users, session time " << r.endUs << " us): " << r.frames.size() << " frames in "
              << outDir << "\n";
    if (r.tailError) {
      std::cerr << "lensroom-replay: " << journal << ": stopped at " << *r.tailError
                << "; everything before it was replayed\n";
      return cli::kPartial;
    }
    return cli::kOk;
  } catch (const std::exception& e) {
    std::cerr << "lensroom-replay: " << journal << ": " << e.what() << "\n";
    return cli::kFailure;
  }
}
