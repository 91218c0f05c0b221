// lensroom info: describe the EGL/GL device (--gpu). Volume files: see the Volumes issue.
#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <nlohmann/json.hpp>

#include "renderer/gl/egl_context.h"

using namespace lensroom;

int main(int argc, char** argv) {
  CLI::App app{"Describe the GPU (EGL device, GL renderer and version)"};
  bool gpu = false, json = false;
  app.add_flag("--gpu", gpu, "print the EGL vendor, GL renderer and version");
  app.add_flag("--json", json, "print one JSON object");
  CLI11_PARSE(app, argc, argv);
  if (!gpu) {
    fmt::print(stderr, "lensroom info: give --gpu\n{}", app.help());
    return 2;
  }
  try {
    auto ctx = gl::EglContext::create();
    const gl::EglInfo& i = ctx->info();
    if (json) {
      nlohmann::json j = {{"egl_platform", i.platform}, {"egl_vendor", i.eglVendor},
                          {"egl_version", i.eglVersion}, {"gl_vendor", i.glVendor},
                          {"gl_renderer", i.glRenderer}, {"gl_version", i.glVersion},
                          {"glsl_version", i.glslVersion}};
      fmt::print("{}\n", j.dump(2));
    } else {
      fmt::print("EGL platform: {}\nEGL vendor:   {}\nEGL version:  {}\nGL vendor:    {}\n"
                 "GL renderer:  {}\nGL version:   {}\nGLSL version: {}\n",
                 i.platform, i.eglVendor, i.eglVersion, i.glVendor, i.glRenderer, i.glVersion,
                 i.glslVersion);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom info --gpu: {}\n", e.what());
    return 1;
  }
  return 0;
}
