// lensroom-bench-dissertation [--size N] [--frames N] [--warmup N] [--step S] [--out DIR] [--quick]
// The dissertation's own interactivity case (section 4.3): a head MRI and a head CT in one world
// (scenes/bench-dissertation.json; the CT placed on the MRI by box centres: they are different
// subjects, the dissertation registered one patient's scans with ICP), a cylinder lens of
// 0.3 x 0.3 x 0.45 of the volume, every row of Table 4-1 and the sculpt count sweep of
// Figure 4-6, timed on the GL raycaster, our fps beside the reported ones. Writes
// DIR/dissertation.{csv,json} and each row's last frame in DIR/dissertation/.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <filesystem>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/error_time_util.h"
#include "protocol/cli.h"
#include "renderer/core/io/image_file.h"
#include "renderer/core/presets.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_raycaster.h"

using namespace lensroom;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

struct World {
  glm::dvec3 lo, hi;
  glm::dvec3 extent() const { return hi - lo; }
  glm::dvec3 centre() const { return 0.5 * (lo + hi); }
};

World boundsOf(const Scene& s, const std::string& id) {
  World w;
  datasetWorldBounds(*s.findDataset(id), s.nowUs, &w.lo, &w.hi);
  return w;
}

// The base scene with the CT moved onto the MRI (box centres).
Scene baseScene(const std::string& path) {
  Scene s = loadSceneFile(path);
  const World mri = boundsOf(s, "mri"), ct = boundsOf(s, "ct");
  for (Dataset& d : s.datasets) {
    if (d.id == "ct") d.registration = glm::translate(glm::dmat4(1.0), mri.centre() - ct.centre());
  }
  return s;
}

// How a row's regions are set. Datasets: "mri" or "ct"; TFs: skin (MRI context), mri-focus, bone.
struct RowSpec {
  std::string visualization, focus, context, trace;  // as Table 4-1 words them
  std::string reported;                              // the dissertation's fps
  std::string preset;
  std::string focusDataset;
  std::string traceDataset;  // empty: no trace
  bool fullTrace = false;    // trace poses covering the whole context area
  double subFront = 0.0, subBack = 1.0;
  bool twoUsers = false;
};

std::string tfFor(const std::string& dataset) {
  return dataset == "ct" ? "bone" : "mri-focus";
}

// The 0.3 x 0.3 x 0.45 cylinder lens, axis along the view, front face at the context's front.
Solid dissertationLens(const Scene& s, const User& u, glm::dvec3 offset = glm::dvec3(0.0)) {
  const World w = boundsOf(s, "mri");
  const glm::dvec3 e = w.extent();
  Solid lens = u.lens.solid;  // orientation from the preset: local z along the view
  lens.shape = SolidShape::Cylinder;
  const glm::dvec3 fwd = u.camera.forward();
  const double depth = std::abs(fwd.x) * e.x + std::abs(fwd.y) * e.y + std::abs(fwd.z) * e.z;
  lens.size = {0.3 * e.x, 0.3 * e.z, 0.45 * depth};
  const double frontAlong = glm::dot(w.centre(), fwd) - 0.5 * depth;
  lens.pose.position =
      w.centre() + offset + fwd * (frontAlong + 0.5 * lens.size.z - glm::dot(w.centre(), fwd));
  return lens;
}

// Trace poses: a short drag (10 poses over 30 mm) or a grid over the whole context's cross-section.
void setTrace(Scene& s, User& u, bool full) {
  const World w = boundsOf(s, "mri");
  const glm::dvec3 e = w.extent();
  const Pose p0 = u.lens.solid.pose;
  const glm::dvec3 right = glm::normalize(glm::cross(u.camera.forward(), u.camera.up));
  const glm::dvec3 up = glm::normalize(glm::cross(right, u.camera.forward()));
  std::vector<glm::dvec3> offsets;
  if (full) {
    for (int iy = 0; iy < 5; ++iy) {
      for (int ix = 0; ix < 5; ++ix)
        offsets.push_back(right * ((ix - 2) * 0.22 * e.x) + up * ((iy - 2) * 0.22 * e.z));
    }
  } else {
    for (int i = 0; i < 10; ++i) offsets.push_back(right * (-3.0 * (10 - i)));
  }
  u.lensHistory.entries.clear();
  u.lensHistory.enabled = true;
  u.lensHistory.paused = false;
  u.lensHistory.spanUs = 3 * kMicrosPerSecond;
  const TimeUs start = s.nowUs - 2 * kMicrosPerSecond;
  for (std::size_t i = 0; i < offsets.size(); ++i) {
    Pose p = p0;
    p.position += offsets[i];
    u.lensHistory.entries.push_back({start + static_cast<TimeUs>(i) * 50'000, p});
  }
}

Scene buildRow(const Scene& base, const RowSpec& r) {
  Scene s = base;
  s.nowUs = 5 * kMicrosPerSecond;
  User& u = s.users.front();
  const std::string fd = r.focusDataset.empty() ? "mri" : r.focusDataset;
  const std::string td = r.traceDataset.empty() ? fd : r.traceDataset;
  applyPreset(s, u.id, r.preset, {"mri", "skin", fd, tfFor(fd)});
  u.lens.solid = dissertationLens(s, u);
  if (r.preset == "focus-subvolume") {
    u.regions[Region::Focus].subvolumeFromHistory = false;
    u.regions[Region::Focus].subvolumeFront = r.subFront;
    u.regions[Region::Focus].subvolumeBack = r.subBack;
  }
  if (!r.traceDataset.empty()) {
    u.regions[Region::Trace].dataset = td;
    u.regions[Region::Trace].transferFunction = tfFor(td);
    u.regions[Region::Trace].mode = Mode::Volume;
    setTrace(s, u, r.fullTrace);
  } else {
    u.lensHistory.enabled = false;
  }
  if (r.twoUsers) {
    User surgeon = u;
    surgeon.id = "surgeon";
    surgeon.role = "surgeon";
    surgeon.lens.solid = dissertationLens(s, u, glm::dvec3(40.0, 0.0, -20.0));
    s.users.push_back(surgeon);
  }
  return s;
}

std::vector<RowSpec> table41() {
  std::vector<RowSpec> t;
  t.push_back({"Standard F + C", "MRI", "MRI", "-", "59", "focus-context", "mri", ""});
  t.push_back({"Standard F + C", "CT", "MRI", "-", "59", "focus-context", "ct", ""});
  t.push_back({"F + C + FDC (small trace)", "MRI", "MRI", "MRI", "47-59", "focus-driven-context",
               "mri", "mri"});
  t.push_back({"F + C + FDC (trace over all context)", "MRI", "MRI", "MRI", "47 (min of 47-59)",
               "focus-driven-context", "mri", "mri", true});
  t.push_back({"F + C + FDC (small trace)", "MRI", "MRI", "CT", "50-59", "focus-driven-context",
               "mri", "ct"});
  t.push_back({"F + C + FDC (trace over all context)", "MRI", "MRI", "CT", "50 (min of 50-59)",
               "focus-driven-context", "mri", "ct", true});
  t.push_back({"Focus is 2D slice", "CT", "MRI", "-", "59", "focus-slice", "ct", ""});
  t.push_back({"Focus is 2D slice + FDC (small trace)", "CT", "MRI", "MRI", "28-57", "focus-slice",
               "ct", "mri"});
  t.push_back({"Focus is 2D slice + FDC (trace over all context)", "CT", "MRI", "MRI",
               "28 (min of 28-57)", "focus-slice", "ct", "mri", true});
  t.push_back({"Focus is 3DS (thin: two slices apart)", "CT", "MRI", "-", "59 (max of 58-59)",
               "focus-subvolume", "ct", "", false, 0.5, 0.505});
  t.push_back({"Focus is 3DS (whole lens)", "CT", "MRI", "-", "58 (min of 58-59)",
               "focus-subvolume", "ct", "", false, 0.0, 1.0});
  t.push_back({"Focus is 3DS + FDC (small trace, small sub-volume)", "MRI (+ MRI back slice)",
               "MRI", "MRI", "47", "focus-subvolume", "mri", "mri", false, 0.5, 0.6});
  t.push_back({"Focus is 3DS + FDC (all context is trace, whole lens)", "MRI (+ MRI back slice)",
               "MRI", "MRI", "28", "focus-subvolume", "mri", "mri", true, 0.0, 1.0});
  t.push_back({"Focus is 3DS + FDC (small trace, small sub-volume)", "CT (+ CT back slice*)", "MRI",
               "CT", "49", "focus-subvolume", "ct", "ct", false, 0.5, 0.6});
  t.push_back({"Focus is 3DS + FDC (all context is trace, whole lens)", "CT (+ CT back slice*)",
               "MRI", "CT", "29", "focus-subvolume", "ct", "ct", true, 0.0, 1.0});
  RowSpec two{"Surgeon + radiologist (two lenses, 3D volume)",
              "MRI",
              "MRI",
              "-",
              "59",
              "focus-context",
              "mri",
              ""};
  two.twoUsers = true;
  t.push_back(two);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  bench::CommonArgs args;
  args.size = 512;
  double step = 0.5;
  CLI::App app{
      "The dissertation's interactivity case: every row of Table 4-1 and the sculpt sweep of "
      "Figure 4-6 "
      "on the GL raycaster, our fps beside the reported ones",
      "lensroom-bench-dissertation"};
  cli::addVersion(app);
  bench::addCommon(app, args);
  app.add_option("--step", step, "ray step in voxels")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  if (args.quick) args.frames = std::min(args.frames, 2);
  try {
    fs::create_directories(args.outDir);
    const Scene base = baseScene("scenes/bench-dissertation.json");
    auto glr = gl::GlRaycaster::createWithContext();
    RenderSettings settings;
    settings.step = step;
    fmt::print("dissertation case (Table 4-1, Figure 4-6): {}x{}, step {} voxel, GL on {}; {}\n",
               args.size, args.size, step, glr->glRenderer(), bench::cpuModel());
    fmt::print(
        "theirs: NVIDIA Quadro 6000 (2010, 448 CUDA cores, 144 GB/s), viewport not stated; ours: "
        "median of {} frames after {} warm-up\n\n",
        args.frames, args.warmup);
    fmt::print(
        "| visualization | focus | context | trace | reported fps | our ms median | min | max | "
        "our fps | M samples |\n");
    fmt::print("|---|---|---|---|---|---|---|---|---|---|\n");
    json j = {{"size", args.size},
              {"step", step},
              {"gl_renderer", glr->glRenderer()},
              {"cpu", bench::cpuModel()}};
    std::ofstream csv(args.outDir + "/dissertation.csv");
    csv << "table,visualization,focus,context,trace,reported_fps,median_ms,min_ms,max_ms,fps,"
           "samples\n";
    auto timeScene = [&](const Scene& s) {
      // Every user's view is one frame; the row's time is their sum (one GPU serves both).
      bench::Timing total;
      for (const User& u : s.users) {
        FrameSnapshot snap = makeSnapshot(s, u.id);
        snap.viewport = {args.size, args.size};
        const bench::Timing t = bench::timeFrames(*glr, snap, settings, args.frames, args.warmup);
        total.medianMs += t.medianMs;
        total.minMs += t.minMs;
        total.maxMs += t.maxMs;
        total.samples += t.samples;
        if (total.image.width == 0) total.image = t.image;  // the first user's view
      }
      return total;
    };
    fs::create_directories(args.outDir + "/dissertation");
    int rowIndex = 0;
    for (const RowSpec& r : table41()) {
      const Scene s = buildRow(base, r);
      const bench::Timing t = timeScene(s);
      writeImage(args.outDir + fmt::format("/dissertation/table4-1-row{:02}.png", ++rowIndex),
                 t.image);
      const double fps = 1000.0 / t.medianMs;
      fmt::print("| {} | {} | {} | {} | {} | {:.0f} | {:.0f} | {:.0f} | {:.1f} | {:.1f} |\n",
                 r.visualization, r.focus, r.context, r.trace, r.reported, t.medianMs, t.minMs,
                 t.maxMs, fps, t.samples / 1e6);
      std::fflush(stdout);
      csv << fmt::format("4-1,\"{}\",{},{},{},\"{}\",{:.2f},{:.2f},{:.2f},{:.3f},{}\n",
                         r.visualization, r.focus, r.context, r.trace, r.reported, t.medianMs,
                         t.minMs, t.maxMs, fps, t.samples);
      j["table_4_1"].push_back({{"visualization", r.visualization},
                                {"focus", r.focus},
                                {"context", r.context},
                                {"trace", r.trace},
                                {"reported_fps", r.reported},
                                {"median_ms", t.medianMs},
                                {"min_ms", t.minMs},
                                {"max_ms", t.maxMs},
                                {"fps", fps},
                                {"samples", t.samples}});
    }
    fmt::print(
        "\n* our sub-volume's back slice comes from the focus dataset; the dissertation drew an "
        "MRI slice behind a CT sub-volume.\n");

    // Figure 4-6: fps against the number of saved (carved) lenses, two tool sizes.
    fmt::print(
        "\nFigure 4-6: sculpting (arbitrary-focus, saved cylinders carved out of the context)\n\n");
    fmt::print(
        "| saved lenses | tool size | our ms median | min | max | our fps "
        "|\n|---|---|---|---|---|---|\n");
    const std::vector<int> counts =
        args.quick ? std::vector<int>{0, 10, 40} : std::vector<int>{0, 1, 5, 10, 20, 30, 40};
    for (double toolScale : {0.5, 1.0}) {
      for (int n : counts) {
        Scene s = base;
        User& u = s.users.front();
        applyPreset(s, u.id, "arbitrary-focus", {"mri", "skin", "mri", "mri-focus"});
        u.lens.solid = dissertationLens(s, u);
        u.lensHistory.enabled = false;
        s.sculpt.saved.clear();
        const World w = boundsOf(s, "mri");
        const glm::dvec3 right = glm::normalize(glm::cross(u.camera.forward(), u.camera.up));
        const glm::dvec3 up = glm::normalize(glm::cross(right, u.camera.forward()));
        for (int i = 0; i < n; ++i) {
          // A spiral of drilled poses over the face, each a scaled copy of the lens.
          Solid c = u.lens.solid;
          c.size *= glm::dvec3(toolScale, toolScale, 1.0);
          const double a = i * 2.399963, rr = 0.35 * std::sqrt((i + 0.5) / 40.0);
          c.pose.position +=
              right * (rr * std::cos(a) * w.extent().x) + up * (rr * std::sin(a) * w.extent().z);
          s.sculpt.saved.push_back(c);
        }
        const bench::Timing t = timeScene(s);
        writeImage(
            args.outDir + fmt::format("/dissertation/figure4-6-n{}-tool{}.png", n, toolScale),
            t.image);
        fmt::print("| {} | {} | {:.0f} | {:.0f} | {:.0f} | {:.1f} |\n", n,
                   toolScale == 1.0 ? "lens size" : "half the lens", t.medianMs, t.minMs, t.maxMs,
                   1000.0 / t.medianMs);
        std::fflush(stdout);
        csv << fmt::format(
            "4-6,sculpt,{},{},-,\"real time up to 40\",{:.2f},{:.2f},{:.2f},{:.3f},{}\n", n,
            toolScale, t.medianMs, t.minMs, t.maxMs, 1000.0 / t.medianMs, t.samples);
        j["figure_4_6"].push_back({{"saved", n},
                                   {"tool_scale", toolScale},
                                   {"median_ms", t.medianMs},
                                   {"min_ms", t.minMs},
                                   {"max_ms", t.maxMs},
                                   {"fps", 1000.0 / t.medianMs}});
      }
    }
    std::ofstream(args.outDir + "/dissertation.json") << j.dump(2) << "\n";
    fmt::print("\nwrote {0}/dissertation.csv and {0}/dissertation.json\n", args.outDir);
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom bench dissertation: {}\n", e.what());
    return cli::kFailure;
  }
  return cli::kOk;
}
