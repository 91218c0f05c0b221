#pragma once
// Holding a GL frame against the CPU reference: PSNR floor, and evidence when it fails (actual,
// reference, diff PNGs and a metrics JSON in test::artifactDir).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include <fmt/core.h>

#include "renderer/core/image.h"
#include "renderer/core/io/image_file.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "tests/support/test_support.h"

namespace lensroom::test {

struct Comparison {
  ImageMetrics metrics;
  RenderResult gl;
  RenderResult reference;
};

inline void writeEvidence(const std::string& name, const Image& actual, const Image& reference,
                          const ImageMetrics& m, double floorDb) {
  const auto dir = artifactDir(name);
  std::filesystem::create_directories(dir);
  writeImage(dir / "actual.png", actual);
  writeImage(dir / "reference.png", reference);
  writeImage(dir / "diff.png", differenceImage(actual, reference));
  std::ofstream(dir / "metrics.json") << fmt::format(
      "{{\"psnr_rgb\": {}, \"rmse_rgb\": {}, \"max_abs\": {}, \"differing_pixels\": {}, "
      "\"floor_db\": {}}}\n",
      std::isfinite(m.rgb.psnr) ? m.rgb.psnr : 999.0, m.rgb.rmse, m.rgb.maxAbs, m.differingPixels,
      floorDb);
}

// Renders `snap` with both backends at `settings` and expects PSNR(rgb) >= floorDb.
inline Comparison compareWithReference(gl::GlRaycaster& glr, const FrameSnapshot& snap,
                                       const RenderSettings& settings, double floorDb,
                                       const std::string& name) {
  Comparison c;
  ReferenceRenderer ref;
  c.reference = ref.render(snap, settings);
  c.gl = glr.render(snap, settings);
  c.metrics = compareImages(c.gl.image, c.reference.image);
  const double psnr = c.metrics.rgb.psnr;
  ::testing::Test::RecordProperty("psnr_db", fmt::format("{:.1f}", psnr));
  std::printf("%s: PSNR %.1f dB (floor %.1f), max abs %d\n", name.c_str(), psnr, floorDb,
              c.metrics.rgb.maxAbs);
  EXPECT_GE(psnr, floorDb) << name << ": PSNR " << psnr << " dB, RMSE " << c.metrics.rgb.rmse
                           << ", max " << c.metrics.rgb.maxAbs << "; evidence in "
                           << artifactDir(name).string();
  if (!(psnr >= floorDb)) writeEvidence(name, c.gl.image, c.reference.image, c.metrics, floorDb);
  return c;
}

}  // namespace lensroom::test
