// lensroom-replay: re-runs a session journal and writes the frames each view would show
// (`./lensroom replay --help`, README "Journal and replay").
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

#include "protocol/messages.h"
#include "renderer/core/image.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/replay.h"

namespace fs = std::filesystem;
using namespace lensroom;

namespace {

const char* kUsage = R"(Usage: ./lensroom replay JOURNAL --out DIR [--views V,...] [--at T,...] [--every-ms N]
                        [--no-record-frames] [--step S] [--renderer cpu|gl]

Re-runs a session journal (docs/journal-format.md) on its own session clock and writes, per view,
the full-quality frames it would show: one after every record that changed the view, one at
every --at time, and one every --every-ms of session time. Two replays give identical images.

  JOURNAL             a journal segment (journal.lrj, journal.N.lrj) or a journal_dir: its
                      retained segments in order; without journal.lrj the replay starts from
                      the first retained segment's checkpoint
  --out DIR           where to write VIEW-NNNNN.png, frames.json (view, time, record, file) and
                      state.json (the session's state message after the last record)
  --views V,...       birdseye and/or user ids (default: every view)
  --at T,...          session times in microseconds (the header of a live frame carries one)
  --every-ms N        also a frame every N ms of session time
  --no-record-frames  only the --at / --every-ms frames
  --step S            ray step in voxels (default: the journal's render.step)
  --renderer R        cpu (default, the reference) or gl
  --help              this text

Exit status: 0; 1 on an error (it names the record); 3 when the journal has a torn or corrupt tail
(every record before it is replayed and its frames written; the message names the record).
)";

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string journal, outDir, rendererName = "cpu";
  server::ReplayOptions opt;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
        return argv[++i];
      };
      if (a == "--help" || a == "-h") {
        std::cout << kUsage;
        return 0;
      } else if (a == "--out") {
        outDir = value();
      } else if (a == "--views") {
        opt.views = splitList(value());
      } else if (a == "--at") {
        for (const auto& t : splitList(value())) opt.at.push_back(std::stoll(t));
      } else if (a == "--every-ms") {
        opt.everyUs = static_cast<TimeUs>(std::stod(value()) * 1000.0);
        if (opt.everyUs <= 0) throw std::invalid_argument("--every-ms must be > 0");
      } else if (a == "--no-record-frames") {
        opt.everyRecord = false;
      } else if (a == "--step") {
        opt.step = std::stod(value());
        if (!(*opt.step > 0.0)) throw std::invalid_argument("--step must be > 0");
      } else if (a == "--renderer") {
        rendererName = value();
        if (rendererName != "cpu" && rendererName != "gl") throw std::invalid_argument("--renderer: cpu or gl");
      } else if (!a.empty() && a[0] == '-') {
        throw std::invalid_argument("unknown argument " + a);
      } else if (journal.empty()) {
        journal = a;
      } else {
        throw std::invalid_argument("one journal only (" + a + ")");
      }
    }
    if (journal.empty() || outDir.empty()) throw std::invalid_argument("JOURNAL and --out DIR are required");
  } catch (const std::exception& e) {
    std::cerr << "lensroom-replay: " << e.what() << "\n" << kUsage;
    return 2;
  }
  if (rendererName == "gl") opt.renderer = [] { return std::unique_ptr<Renderer>(gl::GlRaycaster::createWithContext()); };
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
      index.push_back({{"view", f.viewName}, {"view_id", f.view}, {"time_us", f.timeUs},
                       {"after_record", f.afterRecord}, {"file", file}});
    }
    std::ofstream(inside("frames.json")) << index.dump(1) << "\n";
    std::ofstream(inside("state.json")) << r.session->stateJson(r.endUs).dump(1) << "\n";
    std::cout << "replayed " << r.records << " inputs (" << r.header.users.size() << " users, session time "
              << r.endUs << " us): " << r.frames.size() << " frames in " << outDir << "\n";
    if (r.tailError) {
      std::cerr << "lensroom-replay: " << journal << ": stopped at " << *r.tailError
                << "; everything before it was replayed\n";
      return 3;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "lensroom-replay: " << journal << ": " << e.what() << "\n";
    return 1;
  }
}
