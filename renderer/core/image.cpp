#include "renderer/core/image.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lensroom {

namespace {
ChannelMetrics finish(double sumSq, std::size_t n, int maxAbs) {
  ChannelMetrics m;
  m.rmse = n > 0 ? std::sqrt(sumSq / static_cast<double>(n)) : 0.0;
  m.psnr = m.rmse > 0 ? 20.0 * std::log10(255.0 / m.rmse) : std::numeric_limits<double>::infinity();
  m.maxAbs = maxAbs;
  return m;
}
}  // namespace

ImageMetrics compareImages(const Image& a, const Image& b) {
  if (a.width != b.width || a.height != b.height) {
    throw ImageError("images differ in size: " + std::to_string(a.width) + "x" +
                     std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                     std::to_string(b.height));
  }
  const std::size_t n = static_cast<std::size_t>(a.width) * a.height;
  std::array<double, 4> sumSq{};
  std::array<int, 4> maxAbs{};
  ImageMetrics m;
  for (std::size_t i = 0; i < n; ++i) {
    bool differs = false;
    for (int c = 0; c < 4; ++c) {
      const int d = std::abs(int(a.rgba[i * 4 + c]) - int(b.rgba[i * 4 + c]));
      sumSq[c] += double(d) * d;
      maxAbs[c] = std::max(maxAbs[c], d);
      differs |= d != 0;
    }
    m.differingPixels += differs ? 1 : 0;
  }
  for (int c = 0; c < 4; ++c) m.channel[c] = finish(sumSq[c], n, maxAbs[c]);
  m.rgb =
      finish(sumSq[0] + sumSq[1] + sumSq[2], n * 3, std::max({maxAbs[0], maxAbs[1], maxAbs[2]}));
  return m;
}

Image differenceImage(const Image& a, const Image& b, int gain) {
  compareImages(a, b);  // size check
  Image d(a.width, a.height);
  for (std::size_t i = 0; i < a.rgba.size(); i += 4) {
    for (int c = 0; c < 3; ++c) {
      const int v = std::abs(int(a.rgba[i + c]) - int(b.rgba[i + c])) * gain;
      d.rgba[i + c] = static_cast<std::uint8_t>(std::min(v, 255));
    }
    d.rgba[i + 3] = 255;
  }
  return d;
}

}  // namespace lensroom
