// lensroom-bench-error_time_peer: our side of the VTK comparison (bench/vtk.sh drives it).
//   export SCENE OUT.json      what VTK needs to render the same frame: volume file and its
//                              world-from-voxel matrix, the context TF as piecewise points in data
//                              units, opacity reference, lighting, camera, background, voxel size.
//   compare SCENE VTKDIR [--sizes 256,512] [--frames N] [--warmup N] [--out DIR]
//                              renders the CPU reference at step 0.125 (the truth) and the GL
//                              raycaster at several steps, reads VTK's PNGs and timings from
//                              VTKDIR/vtk.json, and prints one table of time against error, every
//                              image held against our reference with the one metrics module.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/error_time_util.h"
#include "protocol/cli.h"
#include "renderer/core/io/image_file.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"

using namespace lensroom;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const User& mainUser(const Scene& s) {
  return s.users.front();
}

json exportScene(const fs::path& scenePath, const Scene& scene) {
  const User& u = mainUser(scene);
  const Assignment& ctx = u.regions[Region::Context];
  const Dataset* d = scene.findDataset(ctx.dataset);
  const TransferFunction* tf = scene.findTransferFunction(ctx.transferFunction);
  if (d == nullptr || tf == nullptr || d->path.empty()) {
    throw std::runtime_error("the scene's context needs a dataset read from a file and a TF");
  }
  if (tf->kind != TransferFunction::Kind::Piecewise) {
    throw std::runtime_error("the context TF must be piecewise (VTK gets its points)");
  }
  if (u.lens.enabled || ctx.mode != Mode::Volume) {
    throw std::runtime_error("the VTK scene must be a context volume with the lens off");
  }
  fs::path volPath = d->path;
  if (volPath.is_relative()) volPath = scenePath.parent_path() / volPath;
  const Volume& v = d->frameAt(scene.nowUs);
  const glm::dmat4 m = d->worldFromVoxel(scene.nowUs);
  json mat = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c) row.push_back(m[c][r]);  // glm is column-major: m[col][row]
    mat.push_back(row);
  }
  json colour = json::array(), opacity = json::array();
  for (const auto& p : tf->colour) colour.push_back({p.value, p.rgb.r, p.rgb.g, p.rgb.b});
  for (const auto& p : tf->opacity) opacity.push_back({p.value, p.alpha});
  json lights = json::array();
  for (const auto& l : scene.lighting.lights) {
    lights.push_back({{"direction_view", {l.directionView.x, l.directionView.y, l.directionView.z}},
                      {"colour", {l.colour.r, l.colour.g, l.colour.b}}});
  }
  const Camera& c = u.camera;
  return {
      {"volume", fs::absolute(volPath).lexically_normal().string()},
      {"dims", {v.dims.x, v.dims.y, v.dims.z}},
      {"spacing", {v.spacing().x, v.spacing().y, v.spacing().z}},
      {"world_from_voxel", mat},
      {"value_range", {v.minValue, v.maxValue}},
      {"tf", {{"colour", colour}, {"opacity", opacity}}},
      {"opacity_reference_mm", scene.opacityReferenceMm},
      {"finest_spacing_mm", scene.finestSpacingMm()},
      {"shading", ctx.shading},
      {"lighting",
       {{"ambient", scene.lighting.ambient},
        {"diffuse", scene.lighting.diffuse},
        {"specular", scene.lighting.specular},
        {"shininess", scene.lighting.shininess},
        {"lights", lights}}},
      {"background", {scene.background.r, scene.background.g, scene.background.b}},
      {"camera",
       {{"projection", c.projection == Projection::Perspective ? "perspective" : "orthographic"},
        {"eye", {c.eye.x, c.eye.y, c.eye.z}},
        {"target", {c.target.x, c.target.y, c.target.z}},
        {"up", {c.up.x, c.up.y, c.up.z}},
        {"fov_y_deg", c.fovYDegrees}}}};
}

struct Row {
  std::string renderer;
  int size = 0;
  double stepMm = 0;
  double scale = 1;
  double medianMs = 0, minMs = 0, maxMs = 0;
  double psnr = 0, rmse = 0;
  int maxAbs = 0;
  std::int64_t samples = -1;  // -1: not reported (VTK)
};

int compare(const fs::path& scenePath, const fs::path& vtkDir, const bench::CommonArgs& args,
            const std::vector<int>& sizes) {
  const Scene scene = loadSceneFile(scenePath);
  const double finest = scene.finestSpacingMm();
  std::ifstream vin(vtkDir / "vtk.json");
  if (!vin)
    throw std::runtime_error(
        fmt::format("no {} (run bench/vtk_peer.py first)", (vtkDir / "vtk.json").string()));
  const json vtk = json::parse(vin);

  ReferenceRenderer ref;
  auto glr = gl::GlRaycaster::createWithContext();
  const std::vector<double> steps =
      args.quick ? std::vector<double>{0.5, 2.0} : std::vector<double>{0.25, 0.5, 1.0, 2.0, 4.0};
  std::vector<Row> rows;
  for (int size : sizes) {
    FrameSnapshot snap = makeSnapshot(scene, mainUser(scene).id);
    snap.viewport = {size, size};
    RenderSettings fine;
    fine.step = 0.125;
    const bench::Timing truth = bench::timeFrames(ref, snap, fine, 1, 0);
    writeImage(args.outDir + fmt::format("/ours-reference-{}.png", size), truth.image);
    rows.push_back({"ours cpu reference", size, fine.step * finest, 1, truth.medianMs, truth.minMs,
                    truth.maxMs, INFINITY, 0, 0, truth.samples});
    struct Cfg {
      double step, scale;
    };
    std::vector<Cfg> cfgs;
    for (double s : steps) cfgs.push_back({s, 1.0});
    for (double st : args.quick ? std::vector<double>{1.0} : std::vector<double>{1.0, 2.0, 4.0}) {
      cfgs.push_back({st, 0.5});
    }
    for (const Cfg& c : cfgs) {
      RenderSettings s;
      s.step = c.step;
      s.resolutionScale = c.scale;
      const bench::Timing t = bench::timeFrames(*glr, snap, s, args.frames, args.warmup);
      const ImageMetrics m = bench::errorAgainst(t.image, truth.image);
      if (c.scale == 1.0) {
        writeImage(args.outDir + fmt::format("/ours-gl-{}-step{}.png", size, c.step), t.image);
      }
      rows.push_back({c.scale == 1.0 ? "ours gl" : fmt::format("ours gl scale {}", c.scale), size,
                      c.step * finest, c.scale, t.medianMs, t.minMs, t.maxMs, m.rgb.psnr,
                      m.rgb.rmse, m.rgb.maxAbs, t.samples});
    }
    for (const auto& run : vtk.at("runs")) {
      if (run.at("size").get<int>() != size) continue;
      const Image img = readImage(vtkDir / run.at("png").get<std::string>());
      const ImageMetrics m = bench::errorAgainst(img, truth.image);
      // VTK's image sample distance d casts a ray every d pixels: our resolution scale 1 / d.
      const double isd = run.value("image_sample_distance", 1.0);
      rows.push_back({"vtk " + run.at("mapper").get<std::string>(), size,
                      run.at("step_mm").get<double>(), 1.0 / isd, run.at("median_ms").get<double>(),
                      run.at("min_ms").get<double>(), run.at("max_ms").get<double>(), m.rgb.psnr,
                      m.rgb.rmse, m.rgb.maxAbs, -1});
    }
  }

  fmt::print("VTK peer: {} on {}\n", scenePath.string(), bench::cpuModel());
  fmt::print("ours: GL on {}; VTK {} on {}\n", glr->glRenderer(),
             vtk.value("vtk_version", std::string("?")),
             vtk.value("gl_renderer", std::string("?")));
  fmt::print(
      "error against our CPU reference at step 0.125 voxel ({} mm); frames: median of {} after {} "
      "warm-up\n\n",
      0.125 * finest, args.frames, args.warmup);
  fmt::print(
      "| renderer | size | step mm | resolution scale (VTK: 1 / image sample distance) | ms "
      "median | ms min | ms max | PSNR dB | RMSE | max | samples/s |\n");
  fmt::print("|---|---|---|---|---|---|---|---|---|---|---|\n");
  json jrows = json::array();
  for (const Row& r : rows) {
    const std::string sps =
        r.samples < 0 ? "-" : fmt::format("{:.0f} M", r.samples / (r.medianMs * 1e-3) / 1e6);
    fmt::print("| {} | {} | {} | {:g} | {:.0f} | {:.0f} | {:.0f} | {} | {:.2f} | {} | {} |\n",
               r.renderer, r.size, r.stepMm, r.scale, r.medianMs, r.minMs, r.maxMs,
               std::isfinite(r.psnr) ? bench::psnrText(r.psnr) : std::string("truth"), r.rmse,
               r.maxAbs, sps);
    jrows.push_back({{"renderer", r.renderer},
                     {"size", r.size},
                     {"step_mm", r.stepMm},
                     {"resolution_scale", r.scale},
                     {"median_ms", r.medianMs},
                     {"min_ms", r.minMs},
                     {"max_ms", r.maxMs},
                     {"psnr", bench::finiteOr(r.psnr, 999)},
                     {"rmse", r.rmse},
                     {"max_abs", r.maxAbs},
                     {"samples", r.samples}});
  }

  // Our time at equal error: the fastest GL row at least as accurate as each VTK mapper.
  fmt::print(
      "\n| size | VTK mapper | VTK ms | VTK PSNR | ours at >= that PSNR | ours ms | VTK / ours | "
      "ours at VTK's step ms | VTK / ours (same step) |\n");
  fmt::print("|---|---|---|---|---|---|---|---|---|\n");
  json jeq = json::array();
  for (int size : sizes) {
    for (const Row& v : rows) {
      if (v.size != size || v.renderer.rfind("vtk", 0) != 0) continue;
      const Row* best = nullptr;
      const Row* sameStep = nullptr;
      for (const Row& o : rows) {
        if (o.size != size || o.renderer.rfind("ours gl", 0) != 0) continue;
        if (o.psnr >= v.psnr && (best == nullptr || o.medianMs < best->medianMs)) best = &o;
        if (o.scale == 1.0 && std::abs(o.stepMm - v.stepMm) < 1e-9) sameStep = &o;
      }
      fmt::print("| {} | {} | {:.0f} | {} | {} | {} | {} | {} | {} |\n", size, v.renderer,
                 v.medianMs, bench::psnrText(v.psnr),
                 best ? fmt::format("{} step {} mm ({} dB)", best->renderer, best->stepMm,
                                    bench::psnrText(best->psnr))
                      : "none",
                 best ? fmt::format("{:.0f}", best->medianMs) : "-",
                 best ? fmt::format("{:.2f}x", v.medianMs / best->medianMs) : "-",
                 sameStep ? fmt::format("{:.0f}", sameStep->medianMs) : "-",
                 sameStep ? fmt::format("{:.2f}x", v.medianMs / sameStep->medianMs) : "-");
      jeq.push_back({{"size", size},
                     {"vtk", v.renderer},
                     {"vtk_ms", v.medianMs},
                     {"vtk_psnr", v.psnr},
                     {"ours_ms", best ? best->medianMs : -1},
                     {"ours_step_mm", best ? best->stepMm : -1},
                     {"ours_same_step_ms", sameStep ? sameStep->medianMs : -1}});
    }
  }

  // Fronts against fronts: at each error level, the fastest row of each side that reaches it
  // (both sides swept over their own step and image-resolution knobs). The headline is the worst
  // ratio over the levels both reach, not the best.
  json jfront = json::array();
  for (int size : sizes) {
    auto fastest = [&](const std::string& prefix, double level) -> const Row* {
      const Row* best = nullptr;
      for (const Row& r : rows) {
        if (r.size != size || r.renderer.rfind(prefix, 0) != 0 || !(r.psnr >= level)) continue;
        if (best == nullptr || r.medianMs < best->medianMs) best = &r;
      }
      return best;
    };
    auto describe = [](const Row* r) {
      return r ? fmt::format("{:.0f} ms ({} mm, scale {:g}, {} dB)", r->medianMs, r->stepMm,
                             r->scale, bench::psnrText(r->psnr))
               : std::string("not reached");
    };
    fmt::print(
        "\n{}x{}: the fastest row at or above each error level\n| PSNR level dB | ours | VTK GPU "
        "mapper | VTK fixed-point mapper | VTK's fastest / ours |\n|---|---|---|---|---|\n",
        size, size);
    double worst = INFINITY, bestRatio = 0, worstAt = 0, bestAt = 0;
    for (double level = 35.0; level <= 55.0 + 1e-9; level += 2.5) {
      const Row* o = fastest("ours gl", level);
      const Row* g = fastest("vtk gpu", level);
      const Row* f = fastest("vtk fixed", level);
      const Row* v = g && (!f || g->medianMs <= f->medianMs) ? g : f;
      const double ratio = o && v ? v->medianMs / o->medianMs : NAN;
      if (std::isfinite(ratio)) {
        if (ratio < worst) {
          worst = ratio;
          worstAt = level;
        }
        if (ratio > bestRatio) {
          bestRatio = ratio;
          bestAt = level;
        }
      }
      fmt::print("| {:g} | {} | {} | {} | {} |\n", level, describe(o), describe(g), describe(f),
                 std::isfinite(ratio) ? fmt::format("{:.2f}x", ratio) : std::string("-"));
      jfront.push_back({{"size", size},
                        {"level_db", level},
                        {"ours_ms", o ? o->medianMs : -1},
                        {"vtk_gpu_ms", g ? g->medianMs : -1},
                        {"vtk_fixed_ms", f ? f->medianMs : -1},
                        {"ratio", std::isfinite(ratio) ? json(ratio) : json(nullptr)}});
    }
    if (std::isfinite(worst)) {
      fmt::print(
          "\nheadline {}x{}: ours at worst {:.2f}x the speed of VTK's fastest mapper over the "
          "levels both reach (at {:g} dB), at best {:.2f}x (at {:g} dB)\n",
          size, size, worst, worstAt, bestRatio, bestAt);
    } else {
      fmt::print("\nheadline {}x{}: no error level both reach\n", size, size);
    }
  }
  std::ofstream(args.outDir + "/vtk-compare.json") << json{{"scene", scenePath.string()},
                                                           {"cpu", bench::cpuModel()},
                                                           {"gl_renderer", glr->glRenderer()},
                                                           {"vtk", vtk},
                                                           {"rows", jrows},
                                                           {"equal_error", jeq},
                                                           {"fronts", jfront}}
                                                          .dump(2)
                                                   << "\n";
  std::ofstream csv(args.outDir + "/vtk-compare.csv");
  csv << "renderer,size,step_mm,resolution_scale,median_ms,min_ms,max_ms,psnr,rmse,max_abs,"
         "samples\n";
  for (const Row& r : rows) {
    csv << fmt::format("{},{},{},{},{:.2f},{:.2f},{:.2f},{:.3f},{:.4f},{},{}\n", r.renderer, r.size,
                       r.stepMm, r.scale, r.medianMs, r.minMs, r.maxMs,
                       bench::finiteOr(r.psnr, 999), r.rmse, r.maxAbs, r.samples);
  }
  fmt::print("\nwrote {}/vtk-compare.{{json,csv}} and PNGs\n", args.outDir);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  bench::CommonArgs args;
  std::vector<int> sizes = {256, 512};
  std::string scene, target;
  CLI::App app{"Our side of the VTK comparison (bench/vtk.sh drives it)",
               "lensroom-bench-error_time_peer"};
  cli::addVersion(app);
  app.require_subcommand(1);
  CLI::App* exportCmd =
      app.add_subcommand("export", "write what VTK needs to render the scene's frame to OUT.json");
  exportCmd->add_option("SCENE", scene, "scene file")->required();
  exportCmd->add_option("OUT", target, "the JSON file to write")->required();
  CLI::App* compareCmd = app.add_subcommand(
      "compare",
      "the CPU reference and the GL raycaster against VTK's images and timings in VTKDIR/vtk.json");
  compareCmd->add_option("SCENE", scene, "scene file")->required();
  compareCmd->add_option("VTKDIR", target, "VTK's output directory")->required();
  compareCmd->add_option("--sizes", sizes, "image sides")
      ->delimiter(',')
      ->allow_extra_args(false)
      ->check(CLI::Range(8, 16384));
  bench::addCommon(*compareCmd, args, false);
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  try {
    if (exportCmd->parsed()) {
      const Scene s = loadSceneFile(scene);
      std::ofstream(target) << exportScene(scene, s).dump(2) << "\n";
      return cli::kOk;
    }
    fs::create_directories(args.outDir);
    return compare(scene, target, args, sizes);
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom-bench-error_time_peer: {}\n", e.what());
    return cli::kFailure;
  }
}
