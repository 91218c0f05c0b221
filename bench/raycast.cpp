// lensroom bench raycast [SCENE.json] [--size N] [--frames N]: the GL raycaster's time per frame
// (median of repeated frames, after one warm-up frame that uploads and compiles) next to its PSNR
// against the CPU reference at a fine step (0.125 voxels), per step, per skipping switch and per
// shading source (central differences or the precomputed gradient texel), for the compute and the
// fragment path.
#include <fmt/core.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "renderer/core/image.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"

using namespace lensroom;

int main(int argc, char** argv) {
  std::string scenePath = "scenes/default.json";
  int size = 256, frames = 5;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--size") == 0 && i + 1 < argc) {
      size = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--frames") == 0 && i + 1 < argc) {
      frames = std::atoi(argv[++i]);
    } else {
      scenePath = argv[i];
    }
  }
  try {
    const Scene scene = loadSceneFile(scenePath);
    FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
    snap.viewport = {size, size};
    RenderSettings fine;
    fine.step = 0.125;
    ReferenceRenderer ref;
    const Image truth = ref.render(snap, fine).image;

    auto glr = gl::GlRaycaster::createWithContext();
    fmt::print("scene {} at {}x{} on {}; PSNR against the CPU reference at step 0.125\n", scenePath,
               size, size, glr->glRenderer());
    fmt::print("{:<9} {:>8} {:>5} {:>6} {:>6} {:>6} {:>10} {:>8} {:>12}\n", "path", "shading", "step",
               "bricks", "segs", "early", "ms/frame", "PSNR", "samples");
    struct Row {
      bool compute;
      double step;
      bool bricks, segments, early;
      gl::ShadingTexel shading = gl::GlOptions{}.shading;
    };
    std::vector<Row> rows;
    for (bool compute : {true, false}) rows.push_back({compute, 0.5, true, true, true});
    for (gl::ShadingTexel t : {gl::ShadingTexel::Central, gl::ShadingTexel::Texel8, gl::ShadingTexel::Texel16}) {
      rows.push_back({false, 0.5, true, true, true, t});
    }
    for (double step : {0.25, 1.0, 2.0}) rows.push_back({false, step, true, true, true});
    rows.push_back({false, 0.5, false, true, true});
    rows.push_back({false, 0.5, true, false, true});
    rows.push_back({false, 0.5, true, true, false});
    rows.push_back({false, 0.5, false, false, false});
    for (const Row& r : rows) {
      glr->options().shading = r.shading;
      glr->options().compute = r.compute;
      glr->options().brickSkipping = r.bricks;
      glr->options().segmentSkipping = r.segments;
      RenderSettings s;
      s.step = r.step;
      s.earlyTermination = r.early ? 0.999 : 2.0;
      RenderResult last = glr->render(snap, s);  // warm-up: compile, upload
      std::vector<double> ms;
      for (int f = 0; f < frames; ++f) {
        last = glr->render(snap, s);
        ms.push_back(last.stats.ms);
      }
      std::sort(ms.begin(), ms.end());
      const ImageMetrics m = compareImages(last.image, truth);
      fmt::print("{:<9} {:>8} {:>5} {:>6} {:>6} {:>6} {:>10.1f} {:>8.1f} {:>12}\n",
                 r.compute ? "compute" : "fragment", gl::shadingTexelName(r.shading), r.step, r.bricks ? "on" : "off",
                 r.segments ? "on" : "off", r.early ? "on" : "off", ms[ms.size() / 2], m.rgb.psnr,
                 last.stats.samples);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom bench raycast: {}\n", e.what());
    return 1;
  }
  return 0;
}
