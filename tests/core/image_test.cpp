// The metrics module: closed-form PSNR/RMSE on constructed images, and a PNG round trip.
#include "renderer/core/image.h"

#include <gtest/gtest.h>

#include <cmath>

#include "renderer/core/io/image_file.h"
#include "tests/support/test_support.h"

namespace lensroom {
namespace {

TEST(ImageMetricsTest, IdenticalImagesHaveInfinitePsnrAndZeroError) {
  Image a(3, 2);
  a.rgba.assign(a.rgba.size(), 77);
  const ImageMetrics m = compareImages(a, a);
  EXPECT_TRUE(std::isinf(m.rgb.psnr));
  EXPECT_EQ(m.rgb.rmse, 0.0);
  EXPECT_EQ(m.rgb.maxAbs, 0);
  EXPECT_EQ(m.differingPixels, 0u);
}

TEST(ImageMetricsTest, ConstantOffsetGivesClosedFormPsnr) {
  Image a(4, 4), b(4, 4);
  a.rgba.assign(a.rgba.size(), 100);
  b.rgba.assign(b.rgba.size(), 100);
  for (std::size_t i = 0; i < b.rgba.size(); i += 4) b.rgba[i] = 110;  // red +10 everywhere
  const ImageMetrics m = compareImages(a, b);
  EXPECT_DOUBLE_EQ(m.channel[0].rmse, 10.0);
  EXPECT_DOUBLE_EQ(m.channel[0].psnr, 20.0 * std::log10(25.5));
  EXPECT_EQ(m.channel[0].maxAbs, 10);
  EXPECT_EQ(m.channel[1].maxAbs, 0);
  // Over R, G, B together the mean squared error is 100/3.
  EXPECT_NEAR(m.rgb.rmse, std::sqrt(100.0 / 3.0), 1e-12);
  EXPECT_EQ(m.differingPixels, 16u);
}

TEST(ImageMetricsTest, SizeMismatchIsAnErrorThatSaysBothSizes) {
  try {
    compareImages(Image(2, 2), Image(3, 2));
    FAIL();
  } catch (const ImageError& e) {
    EXPECT_NE(std::string(e.what()).find("2x2 vs 3x2"), std::string::npos) << e.what();
  }
}

TEST(ImageIoTest, PngRoundTripIsExact) {
  Image a(5, 3);
  for (std::size_t i = 0; i < a.rgba.size(); ++i) a.rgba[i] = static_cast<std::uint8_t>(i * 37);
  const auto path = test::artifactDir("ImageIoTest") / "roundtrip.png";
  writeImage(path, a);
  const Image b = readImage(path);
  EXPECT_EQ(b.width, 5);
  EXPECT_EQ(b.height, 3);
  EXPECT_EQ(a.rgba, b.rgba);
}

TEST(ImageIoTest, UnreadableFileNamesTheFile) {
  try {
    readImage("/nonexistent/lensroom.png");
    FAIL();
  } catch (const ImageError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/lensroom.png"), std::string::npos);
  }
}

}  // namespace
}  // namespace lensroom
