#include "renderer/core/image.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace lensroom {

void writeImage(const std::filesystem::path& path, const Image& image) {
  auto out = OIIO::ImageOutput::create(path.string());
  if (!out) throw ImageError(path.string() + ": cannot write this image format");
  OIIO::ImageSpec spec(image.width, image.height, 4, OIIO::TypeDesc::UINT8);
  // Our alpha is straight (not premultiplied): stop OIIO from un-premultiplying it on write.
  spec.attribute("oiio:UnassociatedAlpha", 1);
  if (!out->open(path.string(), spec) ||
      !out->write_image(OIIO::TypeDesc::UINT8, image.rgba.data())) {
    throw ImageError(path.string() + ": " + out->geterror());
  }
  out->close();
}

Image readImage(const std::filesystem::path& path) {
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);  // keep straight alpha as stored
  auto in = OIIO::ImageInput::open(path.string(), &config);
  if (!in) throw ImageError(path.string() + ": " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  const int nc = spec.nchannels;
  if (nc < 1 || nc > 4 || spec.depth != 1) {
    throw ImageError(path.string() + ": expected a 2D image with 1-4 channels");
  }
  std::vector<std::uint8_t> raw(static_cast<std::size_t>(spec.width) * spec.height * nc);
  if (!in->read_image(0, 0, 0, nc, OIIO::TypeDesc::UINT8, raw.data())) {
    throw ImageError(path.string() + ": " + in->geterror());
  }
  Image img(spec.width, spec.height);
  for (std::size_t i = 0; i < static_cast<std::size_t>(spec.width) * spec.height; ++i) {
    const std::uint8_t* s = &raw[i * nc];
    std::uint8_t* d = &img.rgba[i * 4];
    if (nc <= 2) {
      d[0] = d[1] = d[2] = s[0];
      d[3] = nc == 2 ? s[1] : 255;
    } else {
      d[0] = s[0];
      d[1] = s[1];
      d[2] = s[2];
      d[3] = nc == 4 ? s[3] : 255;
    }
  }
  return img;
}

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
