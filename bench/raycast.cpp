// lensroom bench raycast [SCENE.json] [--size N] [--frames N] [--quick]: the GL raycaster's time
// per frame (median of repeated frames, after one warm-up frame that uploads and compiles) next to
// its PSNR against the CPU reference at a fine step (0.125 voxels), per step, per skipping switch
// and per shading source (central differences or the precomputed gradient texel), for the compute
// and the fragment path. Last, the default configuration's frame rate through render()
// (synchronous) and through submit()/collect() with one frame in flight (frame N+1 queued before
// frame N's pixels are read), as a server loop would call it.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "protocol/cli.h"
#include "renderer/core/image.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"

using namespace lensroom;

namespace {
// CPU time of the whole process (llvmpipe's render threads included): on a machine shared with
// other jobs this moves far less than the wall clock, so rows stay comparable within a run.
double processCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}
}  // namespace

int main(int argc, char** argv) {
  std::string scenePath = "scenes/default.json";
  int size = 256, frames = 5;
  bool quick = false;  // only the compute and fragment rows of the default configuration
  CLI::App app{"The GL raycaster's time per frame next to its PSNR against the CPU reference",
               "lensroom-bench-raycast"};
  cli::addVersion(app);
  app.add_option("scene", scenePath, "scene file (default: scenes/default.json)");
  app.add_option("--size", size, "image side in pixels")->check(CLI::Range(8, 4096));
  app.add_option("--frames", frames, "timed frames per row (median)")->check(CLI::Range(1, 1000));
  app.add_flag("--quick", quick, "only the compute and fragment rows of the default configuration");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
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
    fmt::print("{:<9} {:>8} {:>5} {:>6} {:>6} {:>6} {:>10} {:>8} {:>8} {:>12}\n", "path", "shading",
               "step", "bricks", "segs", "early", "ms/frame", "cpu ms", "PSNR", "samples");
    struct Row {
      bool compute;
      double step;
      bool bricks, segments;
      double early;  // early-termination threshold; > 1: off
      gl::ShadingTexel shading = gl::GlOptions{}.shading;
    };
    std::vector<Row> rows;
    const double on = RenderSettings{}.earlyTermination, off = 2.0;
    for (bool compute : {true, false}) rows.push_back({compute, 0.5, true, true, on});
    if (!quick) {
      for (gl::ShadingTexel t :
           {gl::ShadingTexel::Central, gl::ShadingTexel::Texel8, gl::ShadingTexel::Texel16}) {
        rows.push_back({false, 0.5, true, true, on, t});
      }
      for (double step : {0.25, 1.0, 2.0}) rows.push_back({false, step, true, true, on});
      rows.push_back({false, 0.5, false, true, on});
      rows.push_back({false, 0.5, true, false, on});
      rows.push_back({false, 0.5, true, true, off});
      rows.push_back({false, 0.5, false, false, off});
      // The first prototype stopped rays at 0.99: what that threshold buys and costs here.
      rows.push_back({false, 0.5, true, true, 0.99});
      rows.push_back({false, 1.0, true, true, 0.99});
    }
    for (const Row& r : rows) {
      glr->options().shading = r.shading;
      glr->options().compute = r.compute;
      glr->options().brickSkipping = r.bricks;
      glr->options().segmentSkipping = r.segments;
      RenderSettings s;
      s.step = r.step;
      s.earlyTermination = r.early;
      RenderResult last = glr->render(snap, s);  // warm-up: compile, upload
      std::vector<double> ms, cpu;
      for (int f = 0; f < frames; ++f) {
        const double c0 = processCpuMs();
        last = glr->render(snap, s);
        cpu.push_back(processCpuMs() - c0);
        ms.push_back(last.stats.ms);
      }
      std::sort(ms.begin(), ms.end());
      std::sort(cpu.begin(), cpu.end());
      const ImageMetrics m = compareImages(last.image, truth);
      fmt::print("{:<9} {:>8} {:>5} {:>6} {:>6} {:>6} {:>10.1f} {:>8.1f} {:>8.1f} {:>12}\n",
                 r.compute ? "compute" : "fragment", gl::shadingTexelName(r.shading), r.step,
                 r.bricks ? "on" : "off", r.segments ? "on" : "off",
                 r.early > 1.0 ? "off" : fmt::format("{:g}", r.early), ms[ms.size() / 2],
                 cpu[cpu.size() / 2], m.rgb.psnr, last.stats.samples);
    }
    {
      glr->options() = gl::GlOptions{};
      const RenderSettings s;
      const int n = std::max(frames, 4);
      glr->render(snap, s);
      const auto t0 = std::chrono::steady_clock::now();
      for (int f = 0; f < n; ++f) glr->render(snap, s);
      const auto t1 = std::chrono::steady_clock::now();
      glr->submit(snap, s);
      Image last;
      for (int f = 1; f < n; ++f) {
        glr->submit(snap, s);
        last = glr->collect().image;
      }
      last = glr->collect().image;
      const auto t2 = std::chrono::steady_clock::now();
      const auto ms = [&](auto a, auto b) {
        return std::chrono::duration<double, std::milli>(b - a).count() / n;
      };
      fmt::print(
          "readback: render() {:.1f} ms/frame, submit/collect pipelined {:.1f} ms/frame, "
          "PSNR {:.1f} dB ({} frames, default options)\n",
          ms(t0, t1), ms(t1, t2), compareImages(last, truth).rgb.psnr, n);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom bench raycast: {}\n", e.what());
    return 1;
  }
  return 0;
}
