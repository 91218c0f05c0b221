#pragma once
// RGBA8 images (what every renderer produces) and the one metrics module that tests, benchmarks
// and `lensroom compare` share. Image files: renderer/core/io/image_file.h.
#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace lensroom {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;  // row-major, top row first, 4 bytes per pixel

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgba(static_cast<std::size_t>(w) * h * 4, 0) {}
  std::uint8_t* pixel(int x, int y) { return &rgba[(static_cast<std::size_t>(y) * width + x) * 4]; }
  const std::uint8_t* pixel(int x, int y) const {
    return &rgba[(static_cast<std::size_t>(y) * width + x) * 4];
  }
};

class ImageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ChannelMetrics {
  double rmse = 0;  // in 8-bit units
  double psnr = 0;  // dB, +infinity when identical
  int maxAbs = 0;   // largest absolute difference, 8-bit units
};

struct ImageMetrics {
  std::array<ChannelMetrics, 4> channel;  // R, G, B, A
  ChannelMetrics rgb;                     // over the three colour channels together
  std::size_t differingPixels = 0;        // pixels where any channel differs
};

// Compares two images of equal size; throws ImageError if the sizes differ.
ImageMetrics compareImages(const Image& a, const Image& b);

// |a-b| per channel scaled by `gain` (clamped), alpha opaque: the picture a failing test leaves.
Image differenceImage(const Image& a, const Image& b, int gain = 8);

}  // namespace lensroom
