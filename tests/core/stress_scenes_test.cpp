// Stress suite, scene level (docs/stress.md): every tests/stress/*.json case on the CPU reference.
// Each case must give finite pixels, converge as the step shrinks, and show per-pixel region masks
// that equal the exact geometry (no holes, no speckles, no slivers at coincident faces).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <fmt/core.h>

#include "renderer/core/image.h"
#include "renderer/core/io/image_file.h"
#include "testkit/stress_cases.h"
#include "tests/support/test_support.h"

using namespace lensroom;

namespace {

std::filesystem::path volumeDir() {
  return test::artifactDir("stress-volumes");
}

Scene loadCase(const std::string& name) {
  return stress::loadCase(name, volumeDir());
}

RenderSettings settingsAt(double step) {
  RenderSettings r;
  r.step = step;
  r.earlyTermination = 2.0;  // never: the convergence check compares whole integrals
  r.threads = 2;
  return r;
}

Image toImage(const stress::RayImage& r, glm::dvec3 bg) {
  Image img(r.width, r.height);
  auto to8 = [](double v) {
    return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
  };
  for (int y = 0; y < r.height; ++y) {
    for (int x = 0; x < r.width; ++x) {
      const glm::dvec3 c = r.at(x, y).rgb + (1.0 - r.at(x, y).alpha) * bg;
      std::uint8_t* p = img.pixel(x, y);
      p[0] = to8(c.r), p[1] = to8(c.g), p[2] = to8(c.b), p[3] = 255;
    }
  }
  return img;
}

void writeEvidence(const std::string& name, const Image& actual, const Image& reference,
                   const std::string& metrics) {
  const auto dir = test::artifactDir(name);
  writeImage(dir / "actual.png", actual);
  writeImage(dir / "reference.png", reference);
  writeImage(dir / "diff.png", differenceImage(actual, reference));
  std::ofstream(dir / "metrics.json") << metrics << "\n";
}

// No NaN, infinity or out-of-range value in any pixel, at the case's own viewport and a normal
// step, with early termination as the server runs it.
void everyPixelIsFiniteAndInRange(const std::string& name) {
  const Scene s = loadCase(name);
  const FrameSnapshot snap = makeSnapshot(s, "main");
  RenderSettings rs = settingsAt(0.5);
  rs.earlyTermination = 0.999;
  const stress::RayImage img =
      stress::traceAll(snap, rs, snap.viewport.width, snap.viewport.height);
  EXPECT_EQ(stress::badPixels(img), 0) << name;
  // render() must agree with the rays it is made of (same plan, threads, tiles).
  const RenderResult r = ReferenceRenderer().render(snap, rs);
  const ImageMetrics m = compareImages(r.image, toImage(img, s.background));
  EXPECT_EQ(m.differingPixels, 0u) << name;
}

// The reference converges as the step shrinks: against the integral at 1/64 voxel, every halving
// of the step from 1 to 1/16 voxel must cut the error (or the error is already at rounding level).
void referenceConvergesAsStepShrinks(const std::string& name) {
  const Scene s = loadCase(name);
  const FrameSnapshot snap = makeSnapshot(s, "main");
  const int w = snap.viewport.width, h = snap.viewport.height;
  const stress::RayImage truth = stress::traceAll(snap, settingsAt(1.0 / 64.0), w, h);
  std::vector<double> err;
  std::string table;
  stress::RayImage last;
  for (double step : {1.0, 0.5, 0.25, 0.125, 0.0625}) {
    last = stress::traceAll(snap, settingsAt(step), w, h);
    err.push_back(stress::rmse8(last, truth));
    table += fmt::format(" step {}: {:.4g}", step, err.back());
  }
  ::testing::Test::RecordProperty("rmse_by_step", table);
  // Rounding-level floor, in 8-bit units: 1/50 of a level (the transparent and opaque cases are
  // exact at every step).
  const double floor8 = 0.02;
  // Smooth cases converge at second order (ratio ~0.25 per halving); the spike TF reaches alpha 1,
  // an integrable log singularity of the extinction, and converges slowly (ratio ~0.85). A ratio of
  // 0.9 still rejects any case that stalls or diverges.
  bool ok = true;
  for (std::size_t i = 1; i < err.size(); ++i)
    ok = ok && (err[i] <= 0.9 * err[i - 1] || err[i] <= floor8);
  EXPECT_TRUE(ok) << name << ": RMSE vs step 1/64 (8-bit units):" << table;
  if (!ok) {
    writeEvidence("stress-convergence-" + name, toImage(last, s.background),
                  toImage(truth, s.background), fmt::format("{{\"rmse_by_step\": \"{}\"}}", table));
  }
}

// What the exact geometry says of region R along one pixel ray: its length inside R (by the
// precedence rule) and inside R's dataset box (and the context clip for the context), summed over
// the elementary intervals between all solid and box crossings, each classified at its midpoint
// with classifyPoint (not with segmentRay, which is what is under test).
enum class Presence { Absent, Present, Unsure };

Presence expectedPresence(const Scene& s, const FrameSnapshot& snap, Region region,
                          const Ray& ray) {
  const User& u = *s.findUser(snap.userId);
  const RegionGeometry g = regionGeometryAt(s, u, snap.timeUs);
  const RegionSet regs = resolvedRegionsAt(u, snap.timeUs);
  const Dataset& d = *s.findDataset(regs[region].dataset);
  const glm::dmat4 voxelFromWorld = glm::inverse(d.worldFromVoxel(snap.timeUs));
  const glm::dvec3 hi = glm::dvec3(d.frameAt(snap.timeUs).dims) - 0.5;
  std::vector<double> ts = {0.0};
  auto add = [&](const Interval& i) {
    for (double t : {i.t0, i.t1}) {
      if (std::isfinite(t) && t > 0.0) ts.push_back(t);
    }
  };
  if (g.focus) add(intersectSolid(*g.focus, ray));
  for (const Solid& so : g.sculpt) add(intersectSolid(so, ray));
  for (const Solid& so : g.trace) add(intersectSolid(so, ray));
  add(intersectAabb(transformRayAffine(voxelFromWorld, ray), glm::dvec3(-0.5), hi));
  if (region == Region::Context && regs.contextClip) add(intersectSolid(*regs.contextClip, ray));
  std::sort(ts.begin(), ts.end());
  double measure = 0.0;
  for (std::size_t i = 0; i + 1 < ts.size(); ++i) {
    const glm::dvec3 m = ray.at(0.5 * (ts[i] + ts[i + 1]));
    const glm::dvec3 v = transformPoint(voxelFromWorld, m);
    const bool inBox =
        glm::all(glm::greaterThanEqual(v, glm::dvec3(-0.5))) && glm::all(glm::lessThanEqual(v, hi));
    const bool inClip =
        region != Region::Context || !regs.contextClip || containsPoint(*regs.contextClip, m);
    if (inBox && inClip && classifyPoint(g, m) == region) measure += ts[i + 1] - ts[i];
  }
  // Crossings computed in different frames of the same ray differ by rounding: a few ulps of the
  // coordinates (scale S). Below 1e-10 S a piece is rounding (a sliver); above 1e-6 S it is
  // material; in between (grazing chords) the case does not decide.
  const double scale = 1.0 + glm::length(ray.origin) + ts.back();
  if (measure < 1e-10 * scale) return Presence::Absent;
  if (measure > 1e-6 * scale) return Presence::Present;
  return Presence::Unsure;
}

// Per region: the scene with only that region drawn, in volume mode through an opaque white TF (so
// any piece of positive length lights its pixel fully), against the exact geometry above.
void regionMasksEqualTheExactGeometry(const std::string& name) {
  const Scene s = loadCase(name);
  const User& u0 = *s.findUser("main");
  int checked = 0;
  for (Region region : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
    if (resolvedRegionsAt(u0, s.nowUs)[region].mode == Mode::Hidden) continue;
    Scene m = s;
    m.background = glm::dvec3(0.0);
    m.transferFunctions["__mask"] = {};
    m.transferFunctions["__mask"].colour = {{0.0, glm::dvec3(1.0)}};
    m.transferFunctions["__mask"].opacity = {{0.0, 1.0}};
    User& u = *m.findUser("main");
    for (Region r : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
      Assignment& a = u.regions[r];
      if (r != region) {
        a.mode = Mode::Hidden;
        continue;
      }
      a.mode = Mode::Volume;
      a.transferFunction = "__mask";
      a.shading = false;
    }
    const FrameSnapshot snap = makeSnapshot(m, "main");
    RenderSettings rs = settingsAt(0.5);
    rs.traceBlending = false;  // the trace drawn with w = 1
    const RenderResult img = ReferenceRenderer().render(snap, rs);
    const int w = img.stats.width, h = img.stats.height;
    Image expected(w, h), actual(w, h);
    int holes = 0, speckles = 0, present = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const bool lit = img.image.pixel(x, y)[0] > 0;
        const Presence p = expectedPresence(m, snap, region, pixelRay(u.camera, w, h, x, y));
        holes += (p == Presence::Present && !lit) ? 1 : 0;
        speckles += (p == Presence::Absent && lit) ? 1 : 0;
        present += p == Presence::Present ? 1 : 0;
        const std::uint8_t e = p == Presence::Present ? 255 : p == Presence::Unsure ? 128 : 0;
        std::uint8_t* ep = expected.pixel(x, y);
        ep[0] = ep[1] = ep[2] = e, ep[3] = 255;
        std::uint8_t* ap = actual.pixel(x, y);
        ap[0] = ap[1] = ap[2] = lit ? 255 : 0, ap[3] = 255;
      }
    }
    ++checked;
    EXPECT_EQ(holes, 0) << name << " region " << regionName(region);
    EXPECT_EQ(speckles, 0) << name << " region " << regionName(region);
    if (holes + speckles > 0) {
      writeEvidence(fmt::format("stress-mask-{}-{}", name, regionName(region)), actual, expected,
                    fmt::format("{{\"holes\": {}, \"speckles\": {}, \"present\": {}}}", holes,
                                speckles, present));
    }
  }
  EXPECT_GT(checked, 0) << "a case with no visible region checks nothing";
}

std::string caseTestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string n = info.param;
  for (char& c : n) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return n;
}

// One test per case (each ctest entry is a process; three per case cost more to start than to run).
class StressScene : public ::testing::TestWithParam<std::string> {};

TEST_P(StressScene, FiniteConvergentAndRegionMasksExact) {
  {
    SCOPED_TRACE("finite pixels");
    everyPixelIsFiniteAndInRange(GetParam());
  }
  {
    SCOPED_TRACE("convergence");
    referenceConvergesAsStepShrinks(GetParam());
  }
  {
    SCOPED_TRACE("region masks");
    regionMasksEqualTheExactGeometry(GetParam());
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, StressScene, ::testing::ValuesIn(stress::caseNames()),
                         caseTestName);

// Every case file renders as given, outside the tests too, once its generated volumes are beside
// it (./lensroom data writes them): the file loaded with the plain loader from a directory holding
// the case and generated/NAME.nii renders what the tests' own generated copy renders.
TEST(StressSceneFiles, RenderAsGivenWithTheirGeneratedVolumesBeside) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / fmt::format("lensroom-stress-files-{}", ::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "generated");
  for (const auto& n : phantoms::stressNames()) {
    writeNifti(phantoms::stressVolume(n), dir / "generated" / (n + ".nii"));
    std::filesystem::copy_file(stress::caseDir() / (n + ".json"), dir / (n + ".json"));
    const Scene asGiven = loadSceneFile(dir / (n + ".json"));
    const Scene tests = stress::loadCase(n, dir / "work");
    FrameSnapshot a = makeSnapshot(asGiven, asGiven.users.front().id);
    FrameSnapshot b = makeSnapshot(tests, tests.users.front().id);
    a.viewport = b.viewport = {32, 32};
    RenderSettings settings;
    settings.step = 1.0;
    EXPECT_EQ(ReferenceRenderer().render(a, settings).image.rgba,
              ReferenceRenderer().render(b, settings).image.rgba)
        << n;
  }
  std::filesystem::remove_all(dir);
  // Where ./lensroom test prepared the data (CI), the checkout's own case files load as they are.
  if (test::inCi()) {
    for (const auto& n : phantoms::stressNames()) {
      EXPECT_NO_THROW(loadSceneFile(stress::caseDir() / (n + ".json"))) << n;
    }
  }
}

}  // namespace
