// The headless demo end to end: the lensroom-meeting binary starts the real lensroom-serve on a
// free loopback port (CPU reference renderer, 64x64 viewports to keep it to seconds), runs the
// scripted meeting through the protocol and writes frames, summary.json and the contact sheet.
// The test reads what it wrote, as someone looking at out/demo/ would.
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/jpeg_decoder.h"
#include "client/meeting/contact_sheet.h"
#include "client/outline.h"
#include "client/png_codec.h"
#include "renderer/core/image.h"
#include "renderer/core/io/image_file.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path meetingBinary() {
  // Test executables live in <build>/tests, tools in <build>/bin.
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin/lensroom-meeting";
}

fs::path freshDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("lensroom-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Runs the binary with `args`, stdout and stderr into `log`; the exit status (-1: no exit).
int run(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  const std::string logPath = log.string();
  const pid_t pid = ::fork();
  if (pid == 0) {
    FILE* f = std::fopen(logPath.c_str(), "w");
    if (f) {
      ::dup2(::fileno(f), STDOUT_FILENO);
      ::dup2(::fileno(f), STDERR_FILENO);
    }
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  if (pid < 0 || ::waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

// A frame file as a client decodes it: PNG (the lossless stills) or JPEG.
client::DecodedImage decode(const fs::path& p) {
  const std::string bytes = readFile(p);
  const auto* data = reinterpret_cast<const std::uint8_t*>(bytes.data());
  client::JpegDecoder d;
  client::DecodedImage img;
  std::string why;
  EXPECT_TRUE(p.extension() == ".png" ? client::decodePng(data, bytes.size(), img, &why)
                                      : d.decode(data, bytes.size(), img, &why))
      << p << ": " << why;
  return img;
}

// Pixels of a contact-sheet cell within 12 levels of a colour.
int pixelsNear(const Image& sheet, int x0, int y0, int side, client::Rgba c) {
  int n = 0;
  for (int y = y0; y < y0 + side; ++y) {
    for (int x = x0; x < x0 + side; ++x) {
      const std::uint8_t* p = sheet.pixel(x, y);
      n += std::abs(p[0] - c.r * 255) < 12 && std::abs(p[1] - c.g * 255) < 12 &&
           std::abs(p[2] - c.b * 255) < 12;
    }
  }
  return n;
}

TEST(Meeting, HeadlessDemoRecordsEveryViewEveryChangeAndTheRefusal) {
  ASSERT_TRUE(fs::exists(meetingBinary())) << meetingBinary();
  if (!fs::exists(sourceDir() / "data/default/ch2.nii.gz") ||
      !fs::exists(sourceDir() / "data/default/ch2bet.nii.gz")) {
    LENSROOM_SKIP_OR_FAIL_IN_CI(
        "data/default is not prepared (deploy/prepare-data.sh): no default scene");
  }
  const fs::path dir = freshDir("meeting");
  constexpr int kThumb = 48;
  const int rc = run({meetingBinary().string(), "--out", dir.string(), "--size", "64x64", "--thumb",
                      std::to_string(kThumb), "--renderer", "cpu", "--scene",
                      (sourceDir() / "scenes/default.json").string()},
                     dir / "stdout.txt");
  const std::string out = readFile(dir / "stdout.txt");
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find(dir.string()), std::string::npos) << "it says where the files are:\n" << out;

  const json summary = json::parse(readFile(dir / "summary.json"));
  const std::vector<std::string> views = summary["views"];
  ASSERT_EQ(views, (std::vector<std::string>{"birdseye", "radiologist", "surgeon"}));
  for (const auto& v : views) EXPECT_GT(summary["frames"][v].get<int>(), 0) << "no frame of " << v;
  EXPECT_EQ(summary["problems"], 0) << summary.dump(1);

  // Every frame written decodes, at the size its header gave (full quality: the viewport).
  std::size_t files = 0;
  for (const auto& step : summary["steps"]) {
    for (const auto& f : step["frame_list"]) {
      ++files;
      const client::DecodedImage img = decode(dir / f["file"].get<std::string>());
      EXPECT_EQ(img.width, f["size"][0].get<int>()) << f;
      EXPECT_EQ(img.height, f["size"][1].get<int>()) << f;
      if (f["full_quality"].get<bool>()) {
        EXPECT_EQ(img.width, 64) << f;
      }
      // The step number is in the name.
      char prefix[8];
      std::snprintf(prefix, sizeof prefix, "s%02d-", step["step"].get<int>());
      EXPECT_EQ(fs::path(f["file"].get<std::string>()).filename().string().rfind(prefix, 0), 0u)
          << f;
    }
  }
  std::size_t onDisk = 0, lossless = 0;
  for (const auto& e : fs::directory_iterator(dir / "frames")) {
    onDisk += e.path().extension() == ".jpg" || e.path().extension() == ".png";
    lossless += e.path().extension() == ".png";
  }
  EXPECT_GT(lossless, 0u) << "the demo's server sends lossless full-quality frames";
  EXPECT_EQ(onDisk, files) << "frames/ holds exactly the frames summary.json lists";

  // Where a step changed a view, that view's frame at the end of the step differs from the one
  // before. The same state renders (CPU reference) and encodes to the very same bytes, so an
  // unchanged view differs by 0; 4 levels leaves room for nothing but the decoder's rounding. The
  // smallest real change here, the surgeon's lens pushed 30 mm along its axis, differs by about 11.
  const auto& steps = summary["steps"];
  ASSERT_GE(steps.size(), 10u);
  for (std::size_t k = 0; k < steps.size(); ++k) {
    EXPECT_TRUE(steps[k]["settled"].get<bool>()) << steps[k]["title"];
    if (k == 0) continue;
    for (const auto& v : steps[k]["changes"]) {
      const std::string before = steps[k - 1]["shown"][v.get<std::string>()],
                        after = steps[k]["shown"][v.get<std::string>()];
      ASSERT_NE(before, after) << "step " << k << " (" << steps[k]["title"]
                               << ") shows no new frame of " << v;
      const client::DecodedImage a = decode(dir / before), b = decode(dir / after);
      ASSERT_EQ(a.rgba.size(), b.rgba.size());
      int maxDiff = 0;
      for (std::size_t i = 0; i < a.rgba.size(); ++i)
        maxDiff = std::max(maxDiff, std::abs(int(a.rgba[i]) - int(b.rgba[i])));
      EXPECT_GT(maxDiff, 4) << "step " << k << " (" << steps[k]["title"] << ") did not change "
                            << v;
    }
  }

  // The surgeon's attempt on the locked lens was refused with the rule named, logged, and changed
  // nothing: no frame of the surgeon's view in that step.
  int refusals = 0;
  for (const auto& step : steps) {
    for (const auto& e : step["errors"]) {
      ++refusals;
      EXPECT_EQ(e["user"], "surgeon") << e;
      EXPECT_EQ(e["code"], "dof_locked") << e;
      EXPECT_TRUE(e["expected"].get<bool>()) << e;
      EXPECT_NE(e["rule"].get<std::string>().find("surgeon.move_lens"), std::string::npos) << e;
      EXPECT_EQ(step["frames"]["surgeon"], 0) << "a refused input changed the surgeon's view";
    }
  }
  EXPECT_EQ(refusals, 1);
  EXPECT_NE(readFile(dir / "meeting.log").find("refused by the server: dof_locked"),
            std::string::npos);

  // The last step saved a lossless still of the radiologist's view: the frame's exact pixels (a
  // PNG frame as received) above a caption, shown in its row of the contact sheet.
  const json& last = steps.back();
  EXPECT_NE(last["title"].get<std::string>().find("still"), std::string::npos) << last["title"];
  const std::string still = last["shown"]["radiologist"];
  EXPECT_EQ(still.rfind("stills/lensroom-radiologist-self-", 0), 0u) << still;
  const std::string from = steps[steps.size() - 2]["shown"]["radiologist"];
  EXPECT_EQ(fs::path(from).extension(), ".png") << "the still's frame is lossless";
  const client::DecodedImage stillImage = decode(dir / still), frame = decode(dir / from);
  ASSERT_EQ(stillImage.width, 64);
  ASSERT_GT(stillImage.height, 64);
  EXPECT_TRUE(std::equal(frame.rgba.begin(), frame.rgba.end(), stillImage.rgba.begin()))
      << "the still holds the frame's pixels exactly";

  // The contact sheet: a row per step, a column per view, at the size of its layout.
  client::meeting::SheetLayout layout;
  layout.thumb = kThumb;
  layout.columns = 3;
  layout.rows = static_cast<int>(steps.size());
  const Image sheet = readImage(dir / "contact-sheet.png");
  EXPECT_EQ(sheet.width, layout.width());
  EXPECT_EQ(sheet.height, layout.height());
  EXPECT_EQ(summary["contact_sheet"]["width"], layout.width());
  // A thumbnail cell holds the frame, not the background: the head is there.
  const std::uint8_t* centre =
      sheet.pixel(layout.cellX(1) + kThumb / 2, layout.cellY(0) + kThumb / 2);
  EXPECT_GT(int(centre[0]) + int(centre[1]) + int(centre[2]), 3 * 40)
      << "the radiologist's first thumbnail is empty";
  // The bird's-eye cells carry the lens outlines the client draws, in each owner's colour (the
  // surgeon's cyan, which the scene's rendering has next to nowhere): the bird's-eye cell of the
  // last row has them, the radiologist's view beside it does not.
  const int row = layout.rows - 1;
  const client::Rgba surgeon = client::ownerColour(1);
  const int outlined = pixelsNear(sheet, layout.cellX(0), layout.cellY(row), kThumb, surgeon);
  EXPECT_GT(outlined, 10) << "no surgeon's outline in the bird's-eye cell";
  EXPECT_LT(pixelsNear(sheet, layout.cellX(1), layout.cellY(row), kThumb, surgeon) * 5, outlined);
  fs::remove_all(dir);
}

TEST(Meeting, BadArgumentsAreNamed) {
  ASSERT_TRUE(fs::exists(meetingBinary())) << meetingBinary();
  const fs::path dir = freshDir("meeting-args");
  EXPECT_EQ(run({meetingBinary().string(), "--size", "12"}, dir / "out.txt"), 2);
  EXPECT_NE(readFile(dir / "out.txt").find("--size"), std::string::npos)
      << readFile(dir / "out.txt");
  EXPECT_EQ(
      run({meetingBinary().string(), "--serve", "/nonexistent/lensroom-serve"}, dir / "out.txt"),
      2);
  EXPECT_NE(readFile(dir / "out.txt").find("/nonexistent/lensroom-serve"), std::string::npos)
      << readFile(dir / "out.txt");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace lensroom::test
