// lensroom phantom: write a deterministic synthetic volume (see renderer/core/phantoms.h).
#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include "renderer/core/phantoms.h"

using namespace lensroom;

int main(int argc, char** argv) {
  CLI::App app{"Write a synthetic phantom volume as NIfTI (.nii or .nii.gz)"};
  std::string name, out;
  int size = 0;
  bool list = false;
  app.add_option("name", name, "phantom: gap-cubes, distractors, sculpt, shepp-logan, slab, sphere");
  app.add_option("--out,-o", out, "output file (.nii.gz or .nii)");
  app.add_option("--size", size, "voxels per axis (default: the phantom's own grid)");
  app.add_flag("--list", list, "list the phantom names");
  CLI11_PARSE(app, argc, argv);
  if (list) {
    for (const auto& n : phantoms::names()) fmt::print("{}\n", n);
    return 0;
  }
  if (name.empty() || out.empty()) {
    fmt::print(stderr, "lensroom phantom: give NAME and --out FILE.nii.gz\n{}", app.help());
    return 2;
  }
  try {
    const Volume v = phantoms::make(name, size);
    writeNifti(v, out);
    fmt::print("{}: {} {}x{}x{}, values {}..{}\n", out, name, v.dims.x, v.dims.y, v.dims.z,
               v.minValue, v.maxValue);
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom phantom: {}\n", e.what());
    return 1;
  }
  return 0;
}
