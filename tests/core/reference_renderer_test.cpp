// The reference renderer against closed-form answers.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "renderer/core/presets.h"
#include "testkit/scenes.h"
#include "tests/support/test_support.h"

using namespace lensroom;
using namespace lensroom::test;

namespace {

FrameSnapshot snap(const Scene& s) {
  return makeSnapshot(s, "main");
}

// Constant density everywhere in a 16^3 box: along an axis-parallel ray the box is one slab of
// thickness 16 mm (voxel extents -0.5 .. 15.5).
Scene slabScene(double alpha) {
  Scene s = emptyScene(8, orthoCamera(8.0));
  s.datasets.push_back(makeDataset("slab", makeVolume(16, [](int, int, int) { return 1.0; })));
  s.transferFunctions["white"] = constantTf(glm::dvec3(1.0), alpha);
  s.users[0].regions[Region::Context] = assignment("slab", "white", Mode::Volume);
  return s;
}

// A smooth wave field in a 40x40 orthographic view with a focus lens on a second TF.
Scene waveScene() {
  Scene s = emptyScene(40, orthoCamera(30.0));
  s.datasets.push_back(makeDataset("v", makeVolume(24, [](int i, int j, int k) {
                                     return 0.5 +
                                            0.5 * std::sin(0.4 * i) * std::cos(0.3 * j + 0.2 * k);
                                   })));
  s.transferFunctions["a"] = rampTf({1.0, 0.8, 0.6}, 0.2);
  s.transferFunctions["b"] = rampTf({0.2, 0.6, 1.0}, 0.6);
  applyPreset(s, "main", "focus-context", {"v", "a", "v", "b"});
  return s;
}

}  // namespace

TEST(ReferenceRenderer, ConstantSlabIsExactBeerLambertAtAnyStep) {
  const double alpha = 0.1;
  const Scene s = slabScene(alpha);
  const double expected = 1.0 - std::pow(1.0 - alpha, 16.0 / s.opacityReferenceMm);
  for (double step : {0.25, 0.37, 0.5, 1.0, 3.0, 7.0}) {
    const RayResult r = traceReferencePixel(snap(s), exactSettings(step), 8, 8, 3, 4);
    // Only rounding of a few dozen multiplications separates the sum from the closed form.
    EXPECT_NEAR(r.alpha, expected, 1e-12) << "step " << step;
    EXPECT_NEAR(r.rgb.r, expected, 1e-12) << "white premultiplied colour equals opacity";
    // Samples: ceil(16 / step) in the one piece.
    EXPECT_EQ(r.samples, static_cast<std::int64_t>(std::ceil(16.0 / step - 1e-9))) << step;
  }
  ReferenceRenderer ref;
  const RenderResult img = ref.render(snap(s), exactSettings(0.5));
  const auto want = static_cast<int>(std::lround(expected * 255.0));
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) {
      ASSERT_EQ(img.image.pixel(x, y)[0], want);
      ASSERT_EQ(img.image.pixel(x, y)[3], 255);
    }
  }
}

TEST(ReferenceRenderer, SphereLensSilhouetteIsExact) {
  const int n = 64;
  Scene s = emptyScene(n, orthoCamera(40.0));
  s.datasets.push_back(makeDataset("c", makeVolume(40, [](int, int, int) { return 1.0; })));
  s.transferFunctions["green"] = constantTf({0.0, 1.0, 0.0}, 0.5);
  User& u = s.users[0];
  u.regions[Region::Focus] = assignment("c", "green", Mode::Volume);
  u.lens.enabled = true;
  u.lens.solid.shape = SolidShape::Sphere;
  u.lens.solid.size = glm::dvec3(22.0);
  u.lens.solid.pose.position = {3.0, 0.0, -2.0};
  const RenderResult img = ReferenceRenderer().render(snap(s), exactSettings(0.5));
  int inside = 0;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      // Independent geometry: pixel centre in the image plane (x right, z up) vs the circle.
      const double wx = (2.0 * (x + 0.5) / n - 1.0) * 20.0, wz = (1.0 - 2.0 * (y + 0.5) / n) * 20.0;
      const double d = std::hypot(wx - 3.0, wz + 2.0);
      if (std::fabs(d - 11.0) < 0.05) continue;  // a grazing chord is too short to reach 1/255
      const bool in = d < 11.0;
      inside += in ? 1 : 0;
      ASSERT_EQ(img.image.pixel(x, y)[1] > 0, in) << x << "," << y << " d=" << d;
      ASSERT_EQ(img.image.pixel(x, y)[0], 0);
    }
  }
  EXPECT_GT(inside, 900);  // the circle covers pi 11^2 / (40/64)^2 ~ 970 pixels
}

TEST(ReferenceRenderer, SliceEqualsDirectTrilinearSampling) {
  std::mt19937 rng(1234);  // fixed seed
  std::uniform_real_distribution<double> U(0.0, 100.0);
  std::vector<double> values;
  Volume v = makeVolume(12, [&](int, int, int) { return std::floor(U(rng)); });
  const Volume copy = v;
  Scene s = emptyScene(24, orthoCamera(14.0));
  s.datasets.push_back(makeDataset("r", std::move(v)));
  s.transferFunctions["any"] = constantTf(glm::dvec3(1.0), 1.0);
  User& u = s.users[0];
  Assignment a = assignment("r", "any", Mode::Slice);
  a.sliceDepth = 0.37;
  a.windowLevel = {100.0, 50.0};
  u.regions[Region::Focus] = a;
  u.lens.enabled = true;
  u.lens.solid.shape = SolidShape::Box;
  u.lens.solid.size = {10.0, 10.0, 8.0};
  // Tilted lens: the slice is oblique to the voxel grid.
  u.lens.solid.pose.orientation = glm::normalize(quaternionLookAlong({0.2, 1.0, 0.1}, {0, 0, 1}));
  const FrameSnapshot fs = snap(s);
  const RenderResult img = ReferenceRenderer().render(fs, exactSettings(0.5));
  const Solid& L = u.lens.solid;
  const glm::dvec3 p0 = L.pose.position + (0.37 - 0.5) * 8.0 * L.pose.axis(2);
  const glm::dvec3 nrm = L.pose.axis(2);
  int hits = 0;
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 24; ++x) {
      const Ray r = pixelRay(u.camera, 24, 24, x, y);
      const double t = glm::dot(p0 - r.origin, nrm) / glm::dot(r.direction, nrm);
      const glm::dvec3 hit = r.at(t);
      const RayResult got = traceReferencePixel(fs, exactSettings(0.5), 24, 24, x, y);
      if (!containsPoint(L, hit)) {
        EXPECT_EQ(got.alpha, 0.0);
        continue;
      }
      // Direct trilinear sampling, written out here independently of the renderer.
      const glm::dvec3 p = hit + glm::dvec3(5.5);  // voxel index of the hit (origin at -5.5 mm)
      const int i = static_cast<int>(std::floor(p.x)), j = static_cast<int>(std::floor(p.y)),
                k = static_cast<int>(std::floor(p.z));
      auto at = [&](int a1, int b1, int c1) {
        return static_cast<double>(
            copy.at(std::clamp(a1, 0, 11), std::clamp(b1, 0, 11), std::clamp(c1, 0, 11)));
      };
      const double fx = p.x - i, fy = p.y - j, fz = p.z - k;
      double val = 0.0;
      for (int c = 0; c < 8; ++c) {
        const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
        val += at(i + di, j + dj, k + dk) * (di ? fx : 1 - fx) * (dj ? fy : 1 - fy) *
               (dk ? fz : 1 - fz);
      }
      const double grey = std::clamp(val / 100.0, 0.0, 1.0);
      // The renderer's plane and voxel transforms round differently from this direct form.
      EXPECT_NEAR(got.rgb.r, grey, 1e-9) << x << "," << y;
      EXPECT_EQ(got.alpha, 1.0);
      EXPECT_EQ(got.samples, 1);
      EXPECT_EQ(img.image.pixel(x, y)[0], static_cast<int>(std::lround(grey * 255.0)));
      ++hits;
    }
  }
  EXPECT_GT(hits, 100);
}

TEST(ReferenceRenderer, ChromadepthRedAtFrontBlueAtBack) {
  // Material only in one thin sheet of the sub-volume; the back plane lies where the data is 0
  // (black back slice), so only the volume's chromadepth colour remains.
  auto sheetAt = [](double frontFraction) {
    Scene s = emptyScene(4, orthoCamera(10.0));
    // Lens axis = view axis (+y); depth 0 at y = -10, 1 at y = +10; sub-volume 0.2..0.8 = y -6..6.
    const double y0 = -6.0 + frontFraction * 12.0;
    s.datasets.push_back(makeDataset("d", makeVolume(32, [&](int, int j, int) {
                                       const double y = j - 15.5;
                                       return std::fabs(y - y0) < 1.0 ? 1.0 : 0.0;
                                     })));
    s.transferFunctions["w"] = rampTf(glm::dvec3(1.0), 0.5);
    User& u = s.users[0];
    Assignment a = assignment("d", "w", Mode::Subvolume);
    a.subvolumeFront = 0.2;
    a.subvolumeBack = 0.8;
    a.chromadepth = true;
    a.windowLevel = {1.0, 0.5};
    u.regions[Region::Focus] = a;
    u.lens.enabled = true;
    u.lens.solid.size = {20.0, 20.0, 20.0};
    u.lens.solid.pose.orientation = quaternionLookAlong({0, 1, 0}, {0, 0, 1});
    return traceReferencePixel(snap(s), exactSettings(0.25), 4, 4, 1.5, 1.5);
  };
  const RayResult front = sheetAt(0.1), back = sheetAt(0.8);
  EXPECT_GT(front.alpha, 0.3);
  // The sheets sit at u ~ 0.1 and u ~ 0.8 of the sub-volume: ideal red:blue ratios 9 and 1/4;
  // trilinear interpolation spreads each sheet over +-1 voxel (+-0.08 in u), hence factor 3.
  EXPECT_GT(front.rgb.r, 3.0 * front.rgb.b) << "front sheet is red";
  EXPECT_GT(back.rgb.b, 3.0 * back.rgb.r) << "back sheet is blue";
  // The multiplier (1-u, 0, u) removes green entirely; the back slice samples data 0 -> black.
  EXPECT_NEAR(front.rgb.g, 0.0, 1e-12);
  EXPECT_NEAR(back.rgb.g, 0.0, 1e-12);
}

TEST(ReferenceRenderer, DeterministicRegardlessOfThreadsAndTiles) {
  const Scene s = waveScene();
  ReferenceRenderer ref;
  RenderSettings a;
  a.threads = 1;
  a.tileSize = 16;
  RenderSettings b = a;
  b.threads = 2;
  b.tileSize = 7;
  const RenderResult ra = ref.render(snap(s), a), rb = ref.render(snap(s), b);
  EXPECT_EQ(ra.image.rgba, rb.image.rgba);
  EXPECT_EQ(ra.stats.samples, rb.stats.samples);
}

// A frame drawn in bands (the server's full-quality frames in pieces) is the whole frame's rows,
// byte for byte, whatever the tiles; a band outside the image is refused.
TEST(ReferenceRenderer, ABandIsTheWholeFramesRows) {
  const Scene s = waveScene();
  ReferenceRenderer ref;
  RenderSettings whole;
  whole.tileSize = 7;
  const RenderResult all = ref.render(snap(s), whole);
  ASSERT_EQ(all.image.height, 40);
  std::int64_t samples = 0;
  for (const auto& [b, e] : {std::pair{0, 13}, {13, 14}, {14, 40}}) {
    RenderSettings band = whole;
    band.rowBegin = b;
    band.rowEnd = e;
    const RenderResult r = ref.render(snap(s), band);
    ASSERT_EQ(r.image.width, 40);
    ASSERT_EQ(r.image.height, e - b);
    const std::size_t row = 40 * 4;
    EXPECT_TRUE(std::equal(r.image.rgba.begin(), r.image.rgba.end(),
                           all.image.rgba.begin() + static_cast<std::ptrdiff_t>(b * row)))
        << "rows " << b << ".." << e;
    samples += r.stats.samples;
  }
  EXPECT_EQ(samples, all.stats.samples);
  for (const auto& [b, e] : {std::pair{-1, 4}, {4, 41}, {5, 5}, {9, 3}}) {
    RenderSettings band = whole;
    band.rowBegin = b;
    band.rowEnd = e;
    EXPECT_THROW(ref.render(snap(s), band), std::invalid_argument) << b << ".." << e;
  }
}

TEST(ReferenceRenderer, HalvingTheStepConverges) {
  // A smooth field with a shaded focus lens: the error against a fine step must shrink with the
  // step (midpoint sampling of each piece: error ~ step^2 for smooth integrands).
  Scene s = emptyScene(24, orthoCamera(30.0));
  s.datasets.push_back(makeDataset("v", makeVolume(24, [](int i, int j, int k) {
                                     return 0.5 +
                                            0.5 * std::sin(0.5 * i + 0.3 * k) * std::cos(0.45 * j);
                                   })));
  s.transferFunctions["a"] = rampTf({1.0, 0.8, 0.6}, 0.3);
  s.transferFunctions["b"] = rampTf({0.2, 0.6, 1.0}, 0.8);
  applyPreset(s, "main", "focus-context", {"v", "a", "v", "b"});
  const FrameSnapshot fs = snap(s);
  auto render = [&](double step) {
    std::vector<double> out;
    RenderSettings r = exactSettings(step);
    r.shading = true;
    for (int y = 0; y < 24; y += 2) {
      for (int x = 0; x < 24; x += 2) {
        const RayResult p = traceReferencePixel(fs, r, 24, 24, x, y);
        out.insert(out.end(), {p.rgb.r, p.rgb.g, p.rgb.b, p.alpha});
      }
    }
    return out;
  };
  const std::vector<double> truth = render(1.0 / 32.0);
  auto rmse = [&](const std::vector<double>& v) {
    double e = 0.0;
    for (std::size_t i = 0; i < v.size(); ++i) e += (v[i] - truth[i]) * (v[i] - truth[i]);
    return std::sqrt(e / static_cast<double>(v.size()));
  };
  const double e1 = rmse(render(1.0)), e05 = rmse(render(0.5)), e025 = rmse(render(0.25)),
               e0125 = rmse(render(0.125));
  std::printf("convergence rmse: step 1 %.3g, 0.5 %.3g, 0.25 %.3g, 0.125 %.3g\n", e1, e05, e025,
              e0125);
  // Second-order convergence predicts a factor 4 per halving once the step resolves the field
  // (period ~12 voxels here); 0.5 leaves room for the piece boundaries (lens surface) where the
  // integrand is only piecewise smooth. Steps above 1 voxel are not in the asymptotic range.
  EXPECT_LT(e05, 0.5 * e1);
  EXPECT_LT(e025, 0.5 * e05);
  EXPECT_LT(e0125, 0.5 * e025);
  EXPECT_GT(e0125, 0.0);
}

TEST(ReferenceRenderer, RefusesBadInputWithAReason) {
  Scene s = slabScene(0.1);
  ReferenceRenderer ref;
  RenderSettings bad;
  bad.step = 0.0;
  EXPECT_THROW(ref.render(snap(s), bad), std::invalid_argument);
  FrameSnapshot other = snap(s);
  other.userId = "nobody";
  EXPECT_THROW(ref.render(other, RenderSettings{}), std::invalid_argument);
  s.users[0].regions[Region::Context].dataset = "missing";
  try {
    ref.render(snap(s), RenderSettings{});
    FAIL() << "rendered a scene with a missing dataset";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
  }
}
