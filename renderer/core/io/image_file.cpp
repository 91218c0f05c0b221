#include "renderer/core/io/image_file.h"

#include <OpenImageIO/imageio.h>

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

}  // namespace lensroom
