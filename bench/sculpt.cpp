// lensroom-bench-sculpt [--size N] [--frames N] [--counts 1,10,...] [--methods paper,exact,field]
//                       [--quick] [--out DIR]
// Sculpting at 1 .. 10^4 saved poses (docs/sculpting.md): for every count and method (paper =
// SculptMethod::ParityFloat, the dissertation's float parity; exact; field) on the GL raycaster,
//  - misclassified pixels of the mask scene (testkit/sculpt_cases.h: each pixel measures the
//    length of its ray inside the union) against the CPU reference's exact union, away from a
//    one-pixel edge band, in three views: outside, orthographic with rays along lens faces, and the
//    camera inside the carved region; for the field also against its stated bound (the reference's
//    unions of the solids shrunk and grown by SculptField::boundMm());
//  - time per frame (median over --frames, 1 frame at 10^4 poses) of the carving scene (head
//    context, lens, the sculpt region hidden) from outside, with the reference's own time;
//  - then 100 thin discs along the grazing rays: more pieces per ray than one pass of the exact
//    method holds (4) and than the paper method keeps (64 hits).
// The first frame of each configuration is not timed (shader compilation, the field's update).
// Prints the table, writes DIR/sculpt.csv and DIR/sculpt.json.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/error_time_util.h"
#include "protocol/cli.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "testkit/sculpt_cases.h"

using namespace lensroom;
using nlohmann::json;
namespace sc = lensroom::sculpt_cases;

namespace {

const char* methodName(SculptMethod m) {
  return m == SculptMethod::ParityFloat ? "paper" : m == SculptMethod::Exact ? "exact" : "field";
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct Row {
  int count = 0;
  std::string method;
  int bad[3] = {0, 0, 0};            // misclassified against the exact union, per view
  int outOfBound[3] = {-1, -1, -1};  // field only: outside the stated bound, per view
  double glMs = 0.0, refMs = 0.0;
  int frames = 0;
};

}  // namespace

int main(int argc, char** argv) {
  int size = 128, frames = 5;
  std::vector<int> counts = {1, 10, 40, 100, 1000, 10000};
  std::vector<SculptMethod> methods = {SculptMethod::ParityFloat, SculptMethod::Exact,
                                       SculptMethod::Field};
  std::string outDir = "out/bench";
  std::vector<std::string> methodNames;
  bool quick = false;
  CLI::App app{"Sculpting at 1 .. 10^4 saved poses: misclassified pixels and time per method",
               "lensroom-bench-sculpt"};
  cli::addVersion(app);
  app.add_option("--size", size, "image side in pixels")->check(CLI::Range(8, 4096));
  app.add_option("--frames", frames, "timed frames per row (median)")->check(CLI::Range(1, 1000));
  app.add_option("--counts", counts, "saved pose counts")
      ->delimiter(',')
      ->check(CLI::Range(0, 1000000));
  app.add_option("--methods", methodNames, "methods: paper, exact, field")
      ->delimiter(',')
      ->check(CLI::IsMember({"paper", "exact", "field"}));
  app.add_flag("--quick", quick, "a short smoke run: 64 px, one frame, 1, 40 and 1000 poses");
  app.add_option("--out", outDir, "directory for sculpt.csv and sculpt.json");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  if (quick) {
    if (app.count("--size") == 0) size = 64;
    if (app.count("--frames") == 0) frames = 1;
    if (app.count("--counts") == 0) counts = {1, 40, 1000};
  }
  if (!methodNames.empty()) {
    methods.clear();
    for (const std::string& m : methodNames) {
      methods.push_back(m == "paper"   ? SculptMethod::ParityFloat
                        : m == "exact" ? SculptMethod::Exact
                                       : SculptMethod::Field);
    }
  }
  std::filesystem::create_directories(outDir);
  auto glr = gl::GlRaycaster::createWithContext();
  ReferenceRenderer ref;
  const sc::View views[3] = {sc::View::Outside, sc::View::Grazing, sc::View::Inside};
  const RenderSettings maskSet = sc::maskSettings();
  RenderSettings carveSet;
  carveSet.step = 0.5;
  // The field's stated bound on the phantom's grid (sculpt_field.h), for the grown/shrunk check.
  const Scene base = sc::headScene(size);
  const double boundMm = gl::SculptField::boundMm(base.datasets[0].frames[0]->spacing());

  fmt::print("sculpt bench: {}x{} px, Shepp-Logan 64^3 at 1 mm, GL {}, {}\n", size, size,
             glr->glRenderer(), bench::cpuModel());
  fmt::print(
      "misclassified pixels (of {}) per view outside/grazing/inside; field bound {:.2f} mm\n\n",
      (size - 2) * (size - 2), boundMm);
  fmt::print("{:>6} {:>6} {:>20} {:>20} {:>10} {:>10}\n", "poses", "method", "misclassified o/g/i",
             "field out-of-bound", "GL ms", "ref ms");
  std::vector<Row> rows;
  auto clock = [] { return std::chrono::steady_clock::now(); };
  for (int n : counts) {
    const std::vector<Solid> saved = sc::poses(n, size);
    // Reference images: the exact union per view, and for the field's bound the shrunk and grown
    // ones.
    Image truth[3], shrunk[3], grown[3];
    for (int v = 0; v < 3; ++v) {
      Scene s = sc::maskScene(base);
      sc::setView(s, views[v]);
      s.sculpt.saved = saved;
      truth[v] = ref.render(makeSnapshot(s, "main"), maskSet).image;
      if (std::find(methods.begin(), methods.end(), SculptMethod::Field) != methods.end()) {
        s.sculpt.saved = sc::offsetSolids(saved, -boundMm);
        shrunk[v] = s.sculpt.saved.empty() ? Image(size, size)
                                           : ref.render(makeSnapshot(s, "main"), maskSet).image;
        if (s.sculpt.saved.empty()) {
          for (std::size_t i = 3; i < shrunk[v].rgba.size(); i += 4) shrunk[v].rgba[i] = 255;
        }
        s.sculpt.saved = sc::offsetSolids(saved, boundMm);
        grown[v] = ref.render(makeSnapshot(s, "main"), maskSet).image;
      }
    }
    Scene carve = base;
    sc::setView(carve, sc::View::Outside);
    carve.sculpt.saved = saved;
    const int nFrames = n >= 10000 ? 1 : frames;
    double refMs = 0.0;
    {
      const auto t0 = clock();
      ref.render(makeSnapshot(carve, "main"), carveSet);
      refMs = std::chrono::duration<double, std::milli>(clock() - t0).count();
    }
    for (SculptMethod m : methods) {
      Row row;
      row.count = n;
      row.method = methodName(m);
      row.refMs = refMs;
      row.frames = nFrames;
      for (int v = 0; v < 3; ++v) {
        Scene s = sc::maskScene(base);
        sc::setView(s, views[v]);
        s.sculpt.saved = saved;
        s.sculpt.method = m;
        const Image img = glr->render(makeSnapshot(s, "main"), maskSet).image;
        row.bad[v] = sc::misclassified(img, truth[v], truth[v]);
        if (m == SculptMethod::Field)
          row.outOfBound[v] = sc::misclassified(img, shrunk[v], grown[v]);
      }
      carve.sculpt.method = m;
      const FrameSnapshot snap = makeSnapshot(carve, "main");
      glr->render(snap, carveSet);  // compile, upload, field update
      std::vector<double> ms;
      for (int f = 0; f < nFrames; ++f) ms.push_back(glr->render(snap, carveSet).stats.ms);
      row.glMs = median(ms);
      const std::string oob =
          m == SculptMethod::Field
              ? fmt::format("{}/{}/{}", row.outOfBound[0], row.outOfBound[1], row.outOfBound[2])
              : "-";
      fmt::print("{:>6} {:>6} {:>20} {:>20} {:>10.1f} {:>10.1f}\n", n, row.method,
                 fmt::format("{}/{}/{}", row.bad[0], row.bad[1], row.bad[2]), oob, row.glMs,
                 row.refMs);
      std::fflush(stdout);
      rows.push_back(row);
    }
  }

  // More pieces along a ray than one shader pass holds and than the paper method's 64-hit cap:
  // 100 discs 0.25 mm thick, 0.55 mm apart, along the grazing view's rays.
  fmt::print("\n100 discs along the grazing rays (100 disjoint pieces per ray through them)\n");
  fmt::print("{:>6} {:>14} {:>20} {:>10}\n", "method", "misclassified", "field out-of-bound",
             "GL ms");
  json discs = json::array();
  {
    Scene s = sc::maskScene(base);
    sc::setView(s, sc::View::Grazing);
    for (int i = 0; i < 100; ++i) {
      Solid d;
      d.shape = SolidShape::Cylinder;
      d.size = {16.0, 16.0, 0.25};
      d.pose.position = {3.0, -27.5 + 0.55 * i, -2.0};
      d.pose.orientation = quaternionLookAlong(glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1));
      s.sculpt.saved.push_back(d);
    }
    const Image truth = ref.render(makeSnapshot(s, "main"), maskSet).image;
    Scene lo = s, hi = s;
    lo.sculpt.saved = sc::offsetSolids(s.sculpt.saved, -boundMm);
    hi.sculpt.saved = sc::offsetSolids(s.sculpt.saved, boundMm);
    Image shrunk(size, size);
    for (std::size_t i = 3; i < shrunk.rgba.size(); i += 4) shrunk.rgba[i] = 255;
    if (!lo.sculpt.saved.empty()) shrunk = ref.render(makeSnapshot(lo, "main"), maskSet).image;
    const Image grown = ref.render(makeSnapshot(hi, "main"), maskSet).image;
    for (SculptMethod m : methods) {
      s.sculpt.method = m;
      const FrameSnapshot snap = makeSnapshot(s, "main");
      glr->render(snap, maskSet);
      const RenderResult r = glr->render(snap, maskSet);
      const int bad = sc::misclassified(r.image, truth, truth);
      const int oob = m == SculptMethod::Field ? sc::misclassified(r.image, shrunk, grown) : -1;
      fmt::print("{:>6} {:>14} {:>20} {:>10.1f}\n", methodName(m), bad,
                 m == SculptMethod::Field ? std::to_string(oob) : "-", r.stats.ms);
      discs.push_back({{"method", methodName(m)},
                       {"misclassified", bad},
                       {"field_out_of_bound", oob},
                       {"gl_ms", r.stats.ms}});
    }
  }

  std::ofstream csv(outDir + "/sculpt.csv");
  csv << "poses,method,bad_outside,bad_grazing,bad_inside,field_out_of_bound_outside,"
         "field_out_of_bound_grazing,field_out_of_bound_inside,gl_ms_median,frames,ref_ms\n";
  json j = {{"size", size},
            {"gl_renderer", glr->glRenderer()},
            {"cpu", bench::cpuModel()},
            {"field_bound_mm", boundMm},
            {"rows", json::array()}};
  for (const Row& r : rows) {
    csv << fmt::format("{},{},{},{},{},{},{},{},{:.2f},{},{:.2f}\n", r.count, r.method, r.bad[0],
                       r.bad[1], r.bad[2], r.outOfBound[0], r.outOfBound[1], r.outOfBound[2],
                       r.glMs, r.frames, r.refMs);
    j["rows"].push_back(
        {{"poses", r.count},
         {"method", r.method},
         {"misclassified", {r.bad[0], r.bad[1], r.bad[2]}},
         {"field_out_of_bound", {r.outOfBound[0], r.outOfBound[1], r.outOfBound[2]}},
         {"gl_ms_median", r.glMs},
         {"frames", r.frames},
         {"ref_ms", r.refMs}});
  }
  j["discs_100"] = discs;
  std::ofstream(outDir + "/sculpt.json") << j.dump(2) << "\n";
  fmt::print("\nwrote {0}/sculpt.csv and {0}/sculpt.json\n", outDir);
  return 0;
}
