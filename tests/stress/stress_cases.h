#pragma once
// The stress suite's cases (tests/stress/*.json, docs/stress.md): loading them, the volumes too
// large to commit (generated at run time as NIfTI and read back through loadVolume), and the
// per-pixel checks shared by the CPU tests, the GL tests and bench/stress_sweep. No gtest here, so
// the benchmark can use it too.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "renderer/core/phantoms.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"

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

// A volume of 1 mm voxels centred on the origin, filled by f(i, j, k).
template <typename F>
Volume gridVolume(glm::ivec3 dims, F f) {
  Volume v;
  v.dims = dims;
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[3] = glm::dvec4(-(glm::dvec3(dims) - 1.0) * 0.5, 1.0);
  v.voxels.resize(v.voxelCount());
  for (int k = 0; k < dims.z; ++k) {
    for (int j = 0; j < dims.y; ++j) {
      for (int i = 0; i < dims.x; ++i) v.voxels[v.index(i, j, k)] = static_cast<float>(f(i, j, k));
    }
  }
  v.updateRange();
  return v;
}

// The generated volumes the cases name as "generated/<stem>.nii". Smooth fields in [0, 1], so the
// convergence checks see a continuous signal.
inline Volume generatedVolume(const std::string& stem) {
  if (stem == "flat-512x512x2") {
    return gridVolume({512, 512, 2}, [](int i, int j, int k) {
      return 0.5 + 0.4 * std::sin(i / 23.0) * std::cos(j / 31.0) + 0.1 * k;
    });
  }
  if (stem == "needle-4x4x2000") {
    return gridVolume({4, 4, 2000}, [](int i, int j, int k) {
      return 0.5 + 0.3 * std::sin(k / 40.0) + 0.05 * (i + j);
    });
  }
  throw std::invalid_argument("no generated volume \"" + stem + "\"");
}

// Loads "generated/<stem>.nii" by writing the volume into workDir first (through a temporary name
// and a rename, so parallel test processes never read half a file); other paths as usual.
inline DatasetLoader stressLoader(const std::filesystem::path& workDir) {
  return [workDir](const std::filesystem::path& path, const LoadOptions& options) {
    if (path.parent_path().filename() != "generated") return defaultDatasetLoader()(path, options);
    std::filesystem::create_directories(workDir);
    const std::filesystem::path file = workDir / path.filename();
    if (!std::filesystem::exists(file)) {
      const std::filesystem::path tmp =
          workDir / (path.stem().string() + "." + std::to_string(::getpid()) + ".tmp.nii");
      writeNifti(generatedVolume(path.stem().string()), tmp);
      std::filesystem::rename(tmp, file);
    }
    return loadVolume(file, options).frames;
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
