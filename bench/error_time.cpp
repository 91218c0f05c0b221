// lensroom-bench-error_time [SCENE.json ...] [--size N] [--frames N] [--warmup N] [--out DIR]
//                           [--quick] [--reuse-reference]
// Error against time for the GL raycaster: per scene (default: the head scene, a CT scene, the
// study phantoms and one Colin27 scene per mode: volume, slice, subvolume, trace, sculpt, inner)
// it sweeps the step, the resolution scale and each skip switch, times repeated frames after
// warm-up (median, min, max) and holds each image against the CPU reference at step 0.125 (PSNR,
// RMSE, max error; lower-resolution frames are stretched to the viewport first, as shown). Marks
// each scene's Pareto front (no other row both faster and more accurate) and reports samples per
// second next to the raw throughput of a plain fixed-step march (a minimal shader marching the
// same 3D texture) on the same GL device. Writes DIR/error_time.{csv,json};
// bench/plot_error_time.py draws DIR/error_time.png from the CSV.
#include <GL/glcorearb.h>
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/error_time_util.h"
#include "protocol/cli.h"
#include "renderer/core/io/image_file.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "renderer/gl/gl_objects.h"
#include "renderer/gl/gl_raycaster.h"
#include "renderer/gl/shader_program.h"
#include "renderer/gl/volume_texture.h"

using namespace lensroom;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

struct SceneCase {
  std::string path;
  std::string mode;  // what the row exercises
};

const std::vector<SceneCase>& defaultScenes() {
  static const std::vector<SceneCase> s = {
      {"scenes/default.json", "focus+context (head)"},
      {"scenes/colin-volume-context.json", "volume"},
      {"scenes/colin-focus-slice.json", "slice"},
      {"scenes/colin-focus-subvolume.json", "subvolume"},
      {"scenes/colin-focus-driven-context.json", "trace"},
      {"scenes/colin-arbitrary-focus.json", "sculpt"},
      {"scenes/colin-inner-exploration.json", "inner"},
      {"scenes/ct-focus-context.json", "CT focus+context"},
      {"scenes/shepp-logan-focus-context.json", "phantom shepp-logan"},
      {"scenes/distractors-focus-context.json", "phantom distractors"},
      {"scenes/gap-cubes-focus-slice.json", "phantom gap-cubes slice"},
      {"scenes/sculpt-focus-driven-context.json", "phantom sculpt trace"},
  };
  return s;
}

struct Config {
  std::string name;
  double step = 0.5;
  double scale = 1.0;
  bool bricks = true, segments = true, early = true;
};

std::vector<Config> configs(bool quick) {
  std::vector<Config> c;
  for (double s :
       quick ? std::vector<double>{0.5, 2.0} : std::vector<double>{0.25, 0.5, 1.0, 2.0}) {
    c.push_back({"step", s});
  }
  for (double s : quick ? std::vector<double>{1.0} : std::vector<double>{0.5, 1.0}) {
    c.push_back({"scale 0.5", s, 0.5});
  }
  c.push_back({"bricks off", 0.5, 1.0, false, true, true});
  c.push_back({"segments off", 0.5, 1.0, true, false, true});
  c.push_back({"early term. off", 0.5, 1.0, true, true, false});
  if (!quick) c.push_back({"all skips off", 0.5, 1.0, false, false, false});
  return c;
}

// The raw throughput of a fixed-step march on this GL device: every pixel of a size x size
// target marches `steps` samples of the 3D texture along k (`taps` = 1: one fetch per sample;
// 7: the value and a central-difference gradient, what a shaded sample costs) and composites a
// constant ramp front to back (no early termination, no skipping).
struct MarchResult {
  double ms = 0;
  double samplesPerSecond = 0;
};

MarchResult plainMarch(const Volume& vol, int size, int taps, int frames) {
  static const char* vs =
      "out vec2 uv;\n"
      "void main() {\n"
      "  vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);\n"
      "  uv = p;\n"
      "  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);\n"
      "}\n";
  static const char* fs =
      "in vec2 uv;\n"
      "out vec4 colour;\n"
      "uniform sampler3D vol;\n"
      "uniform int steps;\n"
      "uniform vec3 texel;\n"
      "void main() {\n"
      "  vec4 acc = vec4(0.0);\n"
      "  for (int i = 0; i < steps; ++i) {\n"
      "    vec3 p = vec3(uv, (float(i) + 0.5) / float(steps));\n"
      "    float v = texture(vol, p).r;\n"
      "#if TAPS == 7\n"
      "    vec3 g = vec3(texture(vol, p + vec3(texel.x, 0, 0)).r - texture(vol, p - vec3(texel.x, "
      "0, 0)).r,\n"
      "                  texture(vol, p + vec3(0, texel.y, 0)).r - texture(vol, p - vec3(0, "
      "texel.y, 0)).r,\n"
      "                  texture(vol, p + vec3(0, 0, texel.z)).r - texture(vol, p - vec3(0, 0, "
      "texel.z)).r);\n"
      "    v *= 0.5 + 0.5 * abs(normalize(g + 1e-6).z);\n"
      "#endif\n"
      "    float a = 0.01 * v;\n"
      "    acc += (1.0 - acc.a) * vec4(v * a, v * a, v * a, a);\n"
      "  }\n"
      "  colour = acc;\n"
      "}\n";
  gl::VolumeTexture tex(vol);
  gl::Texture target = gl::makeTexture(GL_TEXTURE_2D);
  glTextureStorage2D(target.id(), 1, GL_RGBA8, size, size);
  gl::Framebuffer fbo = gl::makeFramebuffer();
  glNamedFramebufferTexture(fbo.id(), GL_COLOR_ATTACHMENT0, target.id(), 0);
  gl::VertexArray vao = gl::makeVertexArray();
  const std::vector<gl::Define> defs = {{"TAPS", std::to_string(taps)}};
  const GLuint v = gl::compileStage(GL_VERTEX_SHADER, "bench_march.vert", vs, defs);
  const GLuint f = gl::compileStage(GL_FRAGMENT_SHADER, "bench_march.frag", fs, defs);
  const GLuint prog = glCreateProgram();
  glAttachShader(prog, v);
  glAttachShader(prog, f);
  glLinkProgram(prog);
  glDeleteShader(v);
  glDeleteShader(f);
  const int steps = vol.dims.z * 2;  // step 0.5 voxel along k
  glUseProgram(prog);
  glUniform1i(glGetUniformLocation(prog, "steps"), steps);
  glUniform3f(glGetUniformLocation(prog, "texel"), 1.0f / vol.dims.x, 1.0f / vol.dims.y,
              1.0f / vol.dims.z);
  glUniform1i(glGetUniformLocation(prog, "vol"), 0);
  glBindTextureUnit(0, tex.id());
  glBindFramebuffer(GL_FRAMEBUFFER, fbo.id());
  glViewport(0, 0, size, size);
  glBindVertexArray(vao.id());
  std::vector<double> ms;
  for (int i = 0; i < frames + 1; ++i) {
    glFinish();
    const auto t0 = std::chrono::steady_clock::now();
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glFinish();
    const double t =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (i > 0) ms.push_back(t);  // the first draw compiles the shader's variant
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glUseProgram(0);
  glDeleteProgram(prog);
  std::sort(ms.begin(), ms.end());
  MarchResult r;
  r.ms = ms[ms.size() / 2];
  r.samplesPerSecond = static_cast<double>(size) * size * steps / (r.ms * 1e-3);
  return r;
}

struct Row {
  std::string scene, mode;
  Config cfg;
  bench::Timing t;
  ImageMetrics m;
  bool pareto = false;
};

}  // namespace

int main(int argc, char** argv) {
  bench::CommonArgs args;
  bool reuseReference = false;
  std::vector<std::string> scenePaths;
  CLI::App app{
      "Error against time for the GL raycaster: step, resolution and skip sweeps per scene, with "
      "the "
      "Pareto front",
      "lensroom-bench-error_time"};
  cli::addVersion(app);
  app.add_option("SCENE", scenePaths,
                 "scene files (default: the head, CT, study phantom and Colin27 mode scenes)");
  bench::addCommon(app, args);
  app.add_flag("--reuse-reference", reuseReference,
               "read each scene's CPU reference from DIR/error_time/ when it is there");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  std::vector<SceneCase> scenes;
  for (const std::string& a : scenePaths) scenes.push_back({a, fs::path(a).stem().string()});
  if (scenes.empty()) scenes = defaultScenes();
  if (args.quick) args.frames = std::min(args.frames, 2);
  try {
    const fs::path outDir = args.outDir;
    fs::create_directories(outDir / "error_time");
    auto glr = gl::GlRaycaster::createWithContext();
    ReferenceRenderer ref;
    const int size = args.size;
    fmt::print("error against time: {}x{}, GL on {}; {}\n", size, size, glr->glRenderer(),
               bench::cpuModel());
    fmt::print(
        "each row: median/min/max of {} frames after {} warm-up; error vs the CPU reference at "
        "step 0.125; * = Pareto front of its scene\n",
        args.frames, args.warmup);

    // The machine's limit: a plain march over the default head volume on the same device; each
    // row's counted samples per second are also given as a fraction of the one-fetch march.
    const Scene head = loadSceneFile("scenes/default.json");
    const Volume& vol = head.datasets.front().frameAt(0);
    const MarchResult m1 = plainMarch(vol, size, 1, args.frames);
    const MarchResult m7 = plainMarch(vol, size, 7, args.frames);
    auto ofMarch = [&](const Row& r) {
      return r.t.samples / (r.t.medianMs * 1e-3) / m1.samplesPerSecond;
    };

    std::vector<Row> rows;
    for (const SceneCase& sc : scenes) {
      const Scene scene = loadSceneFile(sc.path);
      FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
      snap.viewport = {size, size};
      const fs::path refPng = outDir / "error_time" /
                              fmt::format("ref-{}-{}.png", fs::path(sc.path).stem().string(), size);
      Image truth;
      if (reuseReference && fs::exists(refPng)) {
        truth = readImage(refPng);
      } else {
        RenderSettings fine;
        fine.step = 0.125;
        truth = ref.render(snap, fine).image;
        writeImage(refPng, truth);
      }
      const std::size_t first = rows.size();
      for (const Config& c : configs(args.quick)) {
        glr->options().brickSkipping = c.bricks;
        glr->options().segmentSkipping = c.segments;
        RenderSettings s;
        s.step = c.step;
        s.resolutionScale = c.scale;
        s.earlyTermination = c.early ? 0.999 : 2.0;
        Row r{sc.path, sc.mode, c, bench::timeFrames(*glr, snap, s, args.frames, args.warmup), {}};
        r.m = bench::errorAgainst(r.t.image, truth);
        rows.push_back(std::move(r));
      }
      glr->options() = {};
      std::vector<double> ms, psnr;
      for (std::size_t i = first; i < rows.size(); ++i) {
        ms.push_back(rows[i].t.medianMs);
        psnr.push_back(bench::finiteOr(rows[i].m.rgb.psnr, 200.0));
      }
      const std::vector<bool> front = bench::paretoFront(ms, psnr);
      for (std::size_t i = first; i < rows.size(); ++i) rows[i].pareto = front[i - first];

      fmt::print("\n### {} ({})\n\n", sc.path, sc.mode);
      fmt::print(
          "| config | step | scale | ms median | min | max | PSNR dB | RMSE | max err | samples | "
          "M samples/s | of the bare march | front |\n");
      fmt::print("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
      for (std::size_t i = first; i < rows.size(); ++i) {
        const Row& r = rows[i];
        fmt::print(
            "| {} | {} | {} | {:.0f} | {:.0f} | {:.0f} | {} | {:.2f} | {} | {:.1f} M | {:.0f} | "
            "{:.2f} | {} |\n",
            r.cfg.name, r.cfg.step, r.cfg.scale, r.t.medianMs, r.t.minMs, r.t.maxMs,
            bench::psnrText(r.m.rgb.psnr), r.m.rgb.rmse, r.m.rgb.maxAbs, r.t.samples / 1e6,
            r.t.samples / (r.t.medianMs * 1e-3) / 1e6, ofMarch(r), r.pareto ? "*" : "");
      }
      std::fflush(stdout);
    }

    double bestSps = 0;
    for (const Row& r : rows) bestSps = std::max(bestSps, r.t.samples / (r.t.medianMs * 1e-3));
    fmt::print(
        "\nplain fixed-step march on the same device ({}x{}, {} samples per ray, no skipping):\n",
        size, size, vol.dims.z * 2);
    fmt::print("| march | ms | M samples/s |\n|---|---|---|\n");
    fmt::print("| 1 fetch per sample | {:.0f} | {:.0f} |\n", m1.ms, m1.samplesPerSecond / 1e6);
    fmt::print("| 7 fetches per sample (value + gradient) | {:.0f} | {:.0f} |\n", m7.ms,
               m7.samplesPerSecond / 1e6);
    fmt::print("| ours, best row above | - | {:.0f} ({:.0f} % of the shaded march) |\n",
               bestSps / 1e6, 100.0 * bestSps / m7.samplesPerSecond);

    json j = {{"size", size},
              {"frames", args.frames},
              {"warmup", args.warmup},
              {"gl_renderer", glr->glRenderer()},
              {"cpu", bench::cpuModel()},
              {"plain_march",
               {{"one_fetch_msps", m1.samplesPerSecond / 1e6},
                {"one_fetch_ms", m1.ms},
                {"seven_fetch_msps", m7.samplesPerSecond / 1e6},
                {"seven_fetch_ms", m7.ms}}}};
    std::ofstream csv(outDir / "error_time.csv");
    csv << "scene,mode,config,step,resolution_scale,bricks,segments,early,median_ms,min_ms,max_ms,"
           "psnr,rmse,max_abs,samples,msamples_per_s,bare_march_fraction,pareto\n";
    for (const Row& r : rows) {
      const double msps = r.t.samples / (r.t.medianMs * 1e-3) / 1e6;
      csv << fmt::format(
          "{},{},{},{},{},{},{},{},{:.2f},{:.2f},{:.2f},{:.3f},{:.4f},{},{},{:.2f},{:.3f},{}\n",
          r.scene, r.mode, r.cfg.name, r.cfg.step, r.cfg.scale, int(r.cfg.bricks),
          int(r.cfg.segments), int(r.cfg.early), r.t.medianMs, r.t.minMs, r.t.maxMs,
          bench::finiteOr(r.m.rgb.psnr, 200.0), r.m.rgb.rmse, r.m.rgb.maxAbs, r.t.samples, msps,
          ofMarch(r), int(r.pareto));
      j["rows"].push_back({{"scene", r.scene},
                           {"mode", r.mode},
                           {"config", r.cfg.name},
                           {"step", r.cfg.step},
                           {"resolution_scale", r.cfg.scale},
                           {"bricks", r.cfg.bricks},
                           {"segments", r.cfg.segments},
                           {"early_termination", r.cfg.early},
                           {"median_ms", r.t.medianMs},
                           {"min_ms", r.t.minMs},
                           {"max_ms", r.t.maxMs},
                           {"psnr", bench::finiteOr(r.m.rgb.psnr, 200.0)},
                           {"rmse", r.m.rgb.rmse},
                           {"max_abs", r.m.rgb.maxAbs},
                           {"samples", r.t.samples},
                           {"msamples_per_s", msps},
                           {"bare_march_fraction", ofMarch(r)},
                           {"pareto", r.pareto}});
    }
    std::ofstream(outDir / "error_time.json") << j.dump(2) << "\n";
    fmt::print("\nwrote {0}/error_time.csv and {0}/error_time.json\n", outDir.string());
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom bench error_time: {}\n", e.what());
    return cli::kFailure;
  }
  return cli::kOk;
}
