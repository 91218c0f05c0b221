// lensroom info: describe a volume file (`info PATH [--json]`) or the EGL/GL device (`--gpu`).
#include <fmt/core.h>

#include <cstdlib>
#include <sstream>

#include <nlohmann/json.hpp>

#include "protocol/cli.h"
#include "renderer/core/io/load.h"
#include "renderer/gl/egl_context.h"

using namespace lensroom;

namespace {
int describeGpu(bool json) {
  try {
    auto ctx = gl::EglContext::create();
    const gl::EglInfo& i = ctx->info();
    if (json) {
      nlohmann::json j = {{"egl_platform", i.platform},   {"egl_vendor", i.eglVendor},
                          {"egl_version", i.eglVersion},  {"gl_vendor", i.glVendor},
                          {"gl_renderer", i.glRenderer},  {"gl_version", i.glVersion},
                          {"glsl_version", i.glslVersion}};
      fmt::print("{}\n", j.dump(2));
    } else {
      fmt::print(
          "EGL platform: {}\nEGL vendor:   {}\nEGL version:  {}\nGL vendor:    {}\n"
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

nlohmann::json rowMajor(const glm::dmat4& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m[0][r], m[1][r], m[2][r], m[3][r]});
  return rows;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Describe a volume file (dims, spacing, type, range, world space) or the GPU",
               "lensroom-info"};
  cli::addVersion(app);
  bool gpu = false, json = false, allFrames = false;
  std::string path, series, spacing, registration;
  int frame = 0;
  double budgetMiB = 0;
  app.add_option(
      "path", path,
      "volume: .nii/.nii.gz, .nrrd/.nhdr, .inv3, DICOM file/dir/DICOMDIR, PNG/TIFF stack dir");
  app.add_flag("--gpu", gpu, "print the EGL vendor, GL renderer and version");
  app.add_flag("--json", json, "print one JSON object");
  app.add_option("--frame", frame, "4D files: which volume (default 0)");
  app.add_flag("--all-frames", allFrames, "4D files: load every volume");
  app.add_option("--series", series, "DICOM: series UID or index among those found");
  bool listSeries = false;
  app.add_flag("--list-series", listSeries, "DICOM: list the series found and stop");
  app.add_option("--spacing", spacing, "image stacks: spacing X,Y,Z in mm");
  app.add_option("--budget-mib", budgetMiB, "memory budget in MiB (default 4096)");
  app.add_option("--registration", registration, "registration transform (.json, .tfm, .txt)");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  if (gpu) return describeGpu(json);
  if (path.empty()) {
    fmt::print(stderr, "lensroom info: give PATH or --gpu\n{}", app.help());
    return cli::kUsage;
  }
  LoadOptions opt;
  opt.frame = frame;
  opt.allFrames = allFrames;
  if (!series.empty()) {
    char* end = nullptr;
    const long idx = std::strtol(series.c_str(), &end, 10);
    if (*end == '\0' && series.size() < 6)
      opt.seriesIndex = static_cast<int>(idx);
    else
      opt.seriesUid = series;
  }
  if (!spacing.empty()) {
    glm::dvec3 s;
    char comma1 = 0, comma2 = 0;
    std::istringstream in(spacing);
    if (!(in >> s.x >> comma1 >> s.y >> comma2 >> s.z) || comma1 != ',' || comma2 != ',') {
      fmt::print(stderr, "lensroom info: --spacing wants X,Y,Z (mm), got '{}'\n", spacing);
      return cli::kUsage;
    }
    opt.stackSpacing = s;
  }
  if (budgetMiB > 0) opt.memoryBudgetBytes = static_cast<std::size_t>(budgetMiB * 1024.0 * 1024.0);
  opt.registrationFile = registration;
  opt.listSeriesOnly = listSeries;
  LoadedVolume lv;
  try {
    lv = loadVolume(path, opt);
  } catch (const LoadError& e) {
    fmt::print(stderr, "lensroom info: {}\n", e.what());
    return 1;
  }
  if (lv.frames.empty()) {
    if (json) {
      fmt::print(
          "{}\n",
          nlohmann::json({{"path", path}, {"format", lv.format}, {"series", lv.series}}).dump(2));
    } else {
      for (const auto& s : lv.series) fmt::print("{}\n", s);
    }
    return 0;
  }
  const Volume& v = lv.frames.front();
  const glm::dvec3 sp = v.spacing();
  const WorldBounds b = worldBounds(v);
  std::size_t bytes = 0;
  for (const Volume& f : lv.frames) bytes += f.bytes();
  if (json) {
    nlohmann::json j = {
        {"path", path},
        {"format", lv.format},
        {"dims", {v.dims.x, v.dims.y, v.dims.z}},
        {"frames", lv.frames.size()},
        {"spacing", {sp.x, sp.y, sp.z}},
        {"type", voxelTypeName(v.storedType)},
        {"range", {v.minValue, v.maxValue}},
        {"world_from_voxel", rowMajor(v.worldFromVoxel)},
        {"orientation", orientationCode(v.worldFromVoxel)},
        {"world_bounds", {{"min", {b.lo.x, b.lo.y, b.lo.z}}, {"max", {b.hi.x, b.hi.y, b.hi.z}}}},
        {"memory_bytes", bytes},
        {"series", lv.series},
        {"notes", lv.notes}};
    if (!lv.seriesUid.empty()) j["series_uid"] = lv.seriesUid;
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  fmt::print("file:        {}\nformat:      {}\n", path, lv.format);
  fmt::print("dims:        {} x {} x {}{}\n", v.dims.x, v.dims.y, v.dims.z,
             lv.frames.size() > 1 ? fmt::format(" x {} frames", lv.frames.size()) : "");
  fmt::print("spacing:     {:.6g} x {:.6g} x {:.6g} mm\n", sp.x, sp.y, sp.z);
  fmt::print("type:        {} (held as float)\n", voxelTypeName(v.storedType));
  fmt::print("range:       {:.6g} .. {:.6g}\n", v.minValue, v.maxValue);
  fmt::print("orientation: {}\n", orientationCode(v.worldFromVoxel));
  fmt::print("worldFromVoxel (mm, RAS):\n");
  for (int r = 0; r < 4; ++r)
    fmt::print("  {:12.6f} {:12.6f} {:12.6f} {:12.6f}\n", v.worldFromVoxel[0][r],
               v.worldFromVoxel[1][r], v.worldFromVoxel[2][r], v.worldFromVoxel[3][r]);
  fmt::print("world box:   ({:.2f}, {:.2f}, {:.2f}) .. ({:.2f}, {:.2f}, {:.2f}) mm (voxel edges)\n",
             b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z);
  fmt::print("memory:      {:.1f} MiB as float\n", static_cast<double>(bytes) / (1024.0 * 1024.0));
  if (!lv.seriesUid.empty()) fmt::print("series:      {}\n", lv.seriesUid);
  for (const auto& s : lv.series) fmt::print("  found {}\n", s);
  for (const auto& n : lv.notes) fmt::print("note:        {}\n", n);
  return 0;
}
