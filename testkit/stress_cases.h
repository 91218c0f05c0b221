#pragma once
// The stress suite's cases (tests/stress/*.json, docs/stress.md): loading them, the volumes too
// large to commit (generated at run time as NIfTI and read back through loadVolume), and the
// per-pixel checks shared by the CPU tests, the GL tests and bench/stress_sweep. The part of the
// kit that loads files (lensroom_testkit_io).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "renderer/core/io/nifti_write.h"
#include "renderer/core/phantoms.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "testkit/scenes.h"

namespace lensroom::stress {

// tests/stress in the checkout (LENSROOM_SOURCE_DIR, set by CTest, else the working directory).
inline std::filesystem::path caseDir() {
  const char* d = std::getenv("LENSROOM_SOURCE_DIR");
  return (d != nullptr ? std::filesystem::path(d) : std::filesystem::current_path()) / "tests" /
         "stress";
}

// Every case, sorted by name (the file stem).
inline std::vector<std::string> caseNames() {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(caseDir())) {
    if (e.path().extension() == ".json") names.push_back(e.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

using test::gridVolume;

// Loads "generated/<stem>.nii" (phantoms::stressVolume(), which ./lensroom data writes beside the
// cases) by writing the volume into workDir first (through a temporary name and a rename, so
// parallel test processes never read half a file), so the tests need no prepared data; other
// paths as usual.
inline DatasetLoader stressLoader(const std::filesystem::path& workDir) {
  return [workDir](const std::filesystem::path& path, const LoadOptions& options) {
    if (path.parent_path().filename() != "generated") return defaultDatasetLoader()(path, options);
    std::filesystem::create_directories(workDir);
    const std::filesystem::path file = workDir / path.filename();
    if (!std::filesystem::exists(file)) {
      const std::filesystem::path tmp =
          workDir / (path.stem().string() + "." + std::to_string(::getpid()) + ".tmp.nii");
      writeNifti(phantoms::stressVolume(path.stem().string()), tmp);
      std::filesystem::rename(tmp, file);
    }
    return LoadedDataset(loadVolume(file, options));
  };
}

inline Scene loadCase(const std::string& name, const std::filesystem::path& workDir) {
  return loadSceneFile(caseDir() / (name + ".json"), stressLoader(workDir));
}

// Every value of the case times 255: voxels, TF points and window/level, so the image is the same
// picture (the reference's pixels are unchanged up to rounding) but an integral 0/1 phantom spans
// the whole byte range (bench stress_sweep --byte-range). The GL raycaster once stored integral
// data of a small range in R8, which llvmpipe filters to 8-bit results, so these cases had to be
// held on byte-range data; it now uses R16 and tests/gl holds the cases as written
// (docs/stress.md).
inline Scene fullByteRange(Scene s) {
  for (Dataset& d : s.datasets) {
    for (auto& f : d.frames) {
      Volume v = *f;
      for (float& x : v.voxels) x *= 255.0f;
      v.updateRange();
      f = std::make_shared<const Volume>(std::move(v));
    }
  }
  for (auto& [id, tf] : s.transferFunctions) {
    for (auto& c : tf.colour) c.value *= 255.0;
    for (auto& o : tf.opacity) o.value *= 255.0;
  }
  for (User& u : s.users) {
    for (Assignment& a : u.regions.assignment) {
      a.windowLevel.window *= 255.0;
      a.windowLevel.level *= 255.0;
    }
  }
  return s;
}

// Every pixel's premultiplied colour and opacity, ray by ray (what render() rounds to 8 bits).
struct RayImage {
  int width = 0, height = 0;
  std::vector<RayResult> px;
  const RayResult& at(int x, int y) const { return px[static_cast<std::size_t>(y) * width + x]; }
};

inline RayImage traceAll(const FrameSnapshot& snap, const RenderSettings& settings, int w, int h) {
  RayImage img;
  img.width = w;
  img.height = h;
  img.px.reserve(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) img.px.push_back(traceReferencePixel(snap, settings, w, h, x, y));
  }
  return img;
}

// Pixels whose colour or opacity is NaN, infinite or outside [0, 1] (beyond rounding).
inline int badPixels(const RayImage& img) {
  int bad = 0;
  for (const RayResult& r : img.px) {
    const bool ok = std::isfinite(r.alpha) && r.alpha >= 0.0 && r.alpha <= 1.0 + 1e-12 &&
                    isFinite(r.rgb) && glm::all(glm::greaterThanEqual(r.rgb, glm::dvec3(-1e-12)));
    bad += ok ? 0 : 1;
  }
  return bad;
}

// RMSE of the premultiplied rgb between two ray images, in 8-bit units.
inline double rmse8(const RayImage& a, const RayImage& b) {
  double sum = 0.0;
  for (std::size_t i = 0; i < a.px.size(); ++i) {
    const glm::dvec3 d = (a.px[i].rgb - b.px[i].rgb) * 255.0;
    sum += glm::dot(d, d);
  }
  return std::sqrt(sum / (3.0 * static_cast<double>(a.px.size())));
}

}  // namespace lensroom::stress
