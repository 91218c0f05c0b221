// lensroom-bench-stress_sweep [CASE ...] [--size N] [--truth-step S] [--no-gl] [--byte-range]
//                             [--out DIR]
// Error against step and against resolution for the stress cases (tests/stress/*.json,
// docs/stress.md): for every case (default: all) it renders the CPU reference at a tiny step as
// the truth, then the reference (and the GL raycaster, when an EGL context opens) at steps 2 ..
// 1/16 voxel and at resolution scales 1/4, 1/2, 1 (step 0.5; lower resolutions stretched back to
// the viewport, as a client shows them), and reports RMSE, PSNR and max error of each against the
// truth (image.h compareImages) next to the time and sample count. So the stability of every fast
// path shows, not only its speed. --byte-range scales every value by 255 first
// (stress::fullByteRange; tests/gl/stress_gltest.cpp once needed it for R8 data). Each backend
// renders each case once before it is timed (shader compilation, uploads). Prints a table, writes
// DIR/stress_sweep.csv.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "protocol/cli.h"
#include "renderer/core/image.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "testkit/stress_cases.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {

// Nearest-neighbour stretch of a low-resolution frame back to the viewport.
Image stretch(const Image& low, int w, int h) {
  if (low.width == w && low.height == h) return low;
  Image out(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int sx = std::min(low.width - 1, x * low.width / w);
      const int sy = std::min(low.height - 1, y * low.height / h);
      const std::uint8_t* s = low.pixel(sx, sy);
      std::copy(s, s + 4, out.pixel(x, y));
    }
  }
  return out;
}

struct Row {
  std::string scene, backend, sweep;
  double step = 0, scale = 1;
  ImageMetrics m;
  double ms = 0;
  std::int64_t samples = 0;
};

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> cases;
  int size = 64;
  double truthStep = 1.0 / 32.0;
  bool useGl = true, byteRange = false;
  fs::path out = "out/bench";
  bool noGl = false;
  CLI::App app{"Error against step and resolution for the stress cases (docs/stress.md)",
               "lensroom-bench-stress_sweep"};
  cli::addVersion(app);
  app.add_option("cases", cases, "stress cases (default: all of tests/stress)");
  app.add_option("--size", size, "image side in pixels")->check(CLI::Range(8, 4096));
  app.add_option("--truth-step", truthStep, "the truth's step in voxels")
      ->check(CLI::PositiveNumber);
  app.add_flag("--no-gl", noGl, "the CPU reference only");
  app.add_flag("--byte-range", byteRange, "scale every value by 255 first (stress::fullByteRange)");
  app.add_option("--out", out, "directory for stress_sweep.csv");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  useGl = !noGl;
  if (cases.empty()) cases = stress::caseNames();
  fs::create_directories(out);
  const fs::path volumes = out / "stress-volumes";

  std::unique_ptr<gl::GlRaycaster> glr;
  if (useGl) {
    try {
      glr = gl::GlRaycaster::createWithContext();
      fmt::print("GL: {}\n", glr->glRenderer());
    } catch (const std::exception& e) {
      fmt::print("GL: not available ({}); reference only\n", e.what());
    }
  }
  ReferenceRenderer ref;
  std::vector<Row> rows;
  fmt::print("{:<32} {:<4} {:<6} {:>7} {:>6} {:>9} {:>8} {:>5} {:>9} {:>11}\n", "case", "gl?",
             "sweep", "step", "scale", "RMSE", "PSNR", "max", "ms", "samples");
  for (const std::string& name : cases) {
    Scene s = stress::loadCase(name, volumes);
    if (byteRange) s = stress::fullByteRange(s);
    for (User& u : s.users) u.viewport = {size, size};
    const FrameSnapshot snap = makeSnapshot(s, "main");
    RenderSettings ts;
    ts.step = truthStep;
    const Image truth = ref.render(snap, ts).image;
    auto measure = [&](Renderer& r, const std::string& sweep, double step, double scale) {
      RenderSettings rs;
      rs.step = step;
      rs.resolutionScale = scale;
      const RenderResult res = r.render(snap, rs);
      Row row{name,         r.name(),
              sweep,        step,
              scale,        compareImages(stretch(res.image, size, size), truth),
              res.stats.ms, res.stats.samples};
      fmt::print("{:<32} {:<4} {:<6} {:>7.4g} {:>6.3g} {:>9.4f} {:>8.2f} {:>5} {:>9.2f} {:>11}\n",
                 name, row.backend, sweep, step, scale, row.m.rgb.rmse,
                 std::isfinite(row.m.rgb.psnr) ? row.m.rgb.psnr : 999.0, row.m.rgb.maxAbs, row.ms,
                 row.samples);
      rows.push_back(row);
    };
    std::vector<Renderer*> backends = {&ref};
    if (glr) backends.push_back(glr.get());
    for (Renderer* r : backends) {
      r->render(snap, RenderSettings{});  // warm-up, not timed
      for (double step : {2.0, 1.0, 0.5, 0.25, 0.125, 0.0625}) measure(*r, "step", step, 1.0);
      for (double scale : {0.25, 0.5, 1.0}) measure(*r, "res", 0.5, scale);
    }
  }
  const fs::path csv = out / "stress_sweep.csv";
  std::ofstream f(csv);
  f << "case,backend,sweep,step,scale,rmse,psnr,max_abs,ms,samples\n";
  for (const Row& r : rows) {
    f << fmt::format("{},{},{},{},{},{},{},{},{},{}\n", r.scene, r.backend, r.sweep, r.step,
                     r.scale, r.m.rgb.rmse, std::isfinite(r.m.rgb.psnr) ? r.m.rgb.psnr : 999.0,
                     r.m.rgb.maxAbs, r.ms, r.samples);
  }
  fmt::print("wrote {} ({} rows; truth: reference at step {} voxel, {}x{})\n", csv.string(),
             rows.size(), truthStep, size, size);
  return 0;
}
