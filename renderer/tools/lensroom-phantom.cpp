// lensroom phantom: write a deterministic synthetic volume (see renderer/core/phantoms.h).
#include <fmt/core.h>

#include <filesystem>

#include "protocol/cli.h"
#include "renderer/core/io/nifti_write.h"
#include "renderer/core/phantoms.h"

using namespace lensroom;

int main(int argc, char** argv) {
  CLI::App app{"Write a synthetic phantom volume as NIfTI (.nii or .nii.gz)", "lensroom-phantom"};
  cli::addVersion(app);
  std::string name, out;
  int size = 0;
  bool list = false;
  std::string stressDir;
  app.add_option("name", name,
                 "phantom: gap-cubes, distractors, sculpt, shepp-logan, slab, sphere");
  app.add_option("--out,-o", out, "output file (.nii.gz or .nii)");
  app.add_option("--size", size, "voxels per axis (default: the phantom's own grid)");
  app.add_flag("--list", list, "list the phantom names");
  app.add_option("--stress-dir", stressDir,
                 "write the stress suite's generated volumes (tests/stress/*.json name them as "
                 "generated/NAME.nii) into DIR instead");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  if (list) {
    for (const auto& n : phantoms::names()) fmt::print("{}\n", n);
    return cli::kOk;
  }
  if (!stressDir.empty()) {
    try {
      std::filesystem::create_directories(stressDir);
      for (const auto& n : phantoms::stressNames()) {
        const std::filesystem::path file = std::filesystem::path(stressDir) / (n + ".nii");
        writeNifti(phantoms::stressVolume(n), file);
        fmt::print("{}\n", file.string());
      }
    } catch (const std::exception& e) {
      fmt::print(stderr, "lensroom phantom: {}\n", e.what());
      return cli::kFailure;
    }
    return cli::kOk;
  }
  if (name.empty() || out.empty()) {
    fmt::print(stderr, "lensroom phantom: give NAME and --out FILE.nii.gz\n{}", app.help());
    return cli::kUsage;
  }
  try {
    const Volume v = phantoms::make(name, size);
    writeNifti(v, out);
    fmt::print("{}: {} {}x{}x{}, values {}..{}\n", out, name, v.dims.x, v.dims.y, v.dims.z,
               v.minValue, v.maxValue);
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom phantom: {}\n", e.what());
    return cli::kFailure;
  }
  return cli::kOk;
}
