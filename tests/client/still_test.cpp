// Lossless frames and saved views: the client's PNG decoder against the server's encoder and
// against broken or hostile streams, and the captioned still F12 writes.
#include <unistd.h>

#include <cstring>
#include <map>
#include <random>

#include <gtest/gtest.h>
#include <zlib.h>

#include "client/png_codec.h"
#include "client/still.h"
#include "server/png.h"
#include "tests/support/test_support.h"

namespace lensroom::client {
namespace {

Image noise(int w, int h, unsigned seed) {
  Image im(w, h);
  std::mt19937 rng(seed);
  for (std::size_t i = 0; i < im.rgba.size(); ++i) {
    im.rgba[i] = i % 4 == 3 ? 255 : static_cast<std::uint8_t>(rng() & 0xff);
  }
  return im;
}

DecodedImage decoded(const Image& im) {
  DecodedImage d;
  d.width = im.width;
  d.height = im.height;
  d.rgba = im.rgba;
  return d;
}

// The PNG's chunks read by hand (length, type, data, CRC), independently of libpng.
struct Chunk {
  std::string type;
  std::string data;
};
std::vector<Chunk> chunksOf(const std::string& png) {
  std::vector<Chunk> out;
  for (std::size_t at = 8; at + 12 <= png.size();) {
    const auto* p = reinterpret_cast<const unsigned char*>(png.data() + at);
    const std::size_t len = (std::size_t{p[0]} << 24) | (p[1] << 16) | (p[2] << 8) | p[3];
    out.push_back({png.substr(at + 4, 4), png.substr(at + 8, len)});
    at += 12 + len;
  }
  return out;
}
// iTXt: keyword NUL, compression flag, method, language NUL, translated keyword NUL, text.
std::map<std::string, std::string> itxtOf(const std::string& png) {
  std::map<std::string, std::string> out;
  for (const Chunk& c : chunksOf(png)) {
    if (c.type != "iTXt") continue;
    const std::size_t k = c.data.find('\0');
    const std::size_t lang = c.data.find('\0', k + 3);
    const std::size_t tr = c.data.find('\0', lang + 1);
    out[c.data.substr(0, k)] = c.data.substr(tr + 1);
  }
  return out;
}
void setU32(std::vector<std::uint8_t>& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
}

TEST(PngFrames, TheServersPngDecodesToEveryPixel) {
  const Image im = noise(37, 23, 1);
  const auto png = server::encodePng(im);
  DecodedImage d;
  std::string why;
  ASSERT_TRUE(decodePng(png.data(), png.size(), d, &why, 37, 23)) << why;
  EXPECT_EQ(d.width, 37);
  EXPECT_EQ(d.height, 23);
  EXPECT_EQ(d.rgba, im.rgba);
  EXPECT_FALSE(d.chromaSubsampled);
}

TEST(PngFrames, BrokenAndHostileStreamsAreRefusedWithAReason) {
  const auto png = server::encodePng(noise(37, 23, 2));
  DecodedImage d;
  std::string why;
  EXPECT_FALSE(decodePng(nullptr, 0, d, &why));
  EXPECT_EQ(why, "empty PNG payload");
  const std::string text = "not a png at all";
  EXPECT_FALSE(decodePng(reinterpret_cast<const std::uint8_t*>(text.data()), text.size(), d, &why));
  EXPECT_NE(why.find("PNG header"), std::string::npos) << why;
  // Another size than the frame header says: refused from the PNG's header.
  EXPECT_FALSE(decodePng(png.data(), png.size(), d, &why, 32, 23));
  EXPECT_EQ(why, "the frame header says 32x23, the PNG is 37x23");
  // Cut short, and one byte of the image data flipped (its chunk's CRC no longer holds).
  EXPECT_FALSE(decodePng(png.data(), png.size() / 2, d, &why));
  EXPECT_NE(why.find("PNG"), std::string::npos) << why;
  auto flipped = png;
  flipped[png.size() - 20] ^= 0x55;
  EXPECT_FALSE(decodePng(flipped.data(), flipped.size(), d, &why)) << "a corrupt IDAT decoded";
  EXPECT_NE(why.find("PNG"), std::string::npos) << why;
  // An IHDR claiming 20000 x 23 pixels (its CRC made right): refused before any allocation.
  auto huge = png;
  setU32(huge, 16, 20000);
  setU32(huge, 29, static_cast<std::uint32_t>(crc32(0, &huge[12], 17)));
  EXPECT_FALSE(decodePng(huge.data(), huge.size(), d, &why));
  EXPECT_EQ(why, "PNG of 20000x23 pixels (1..16384 per side)");
  EXPECT_TRUE(d.rgba.empty()) << "nothing of a refused frame is kept";
}

TEST(Stills, CaptionNamesTheUserTheViewTheTimeAndTheEncoding) {
  EXPECT_EQ(formatSessionTime(83'456'789), "0:01:23.456");
  EXPECT_EQ(formatSessionTime(3'723'000'000), "1:02:03.000");
  EXPECT_EQ(formatSessionTime(-1'500'000), "-0:00:01.500");
  StillInfo info{.userId = "rad", .userName = "Dr. Grey", .role = "radiologist", .view = "self"};
  info.header.sessionTimeUs = 83'456'789;
  info.header.frameNumber = 42;
  info.header.width = 64;
  info.header.height = 48;
  info.header.flags = protocol::kFrameFullQuality;
  info.header.codec = protocol::Codec::Png;
  const auto lines = stillCaption(info);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0], "Lensroom still saved by Dr. Grey [rad] (radiologist)");
  EXPECT_EQ(lines[1], "view self  session time 0:01:23.456  frame 42  64x48");
  EXPECT_EQ(lines[2], "full quality, PNG lossless");
  info.header.flags = 0;
  info.header.codec = protocol::Codec::Jpeg;
  info.header.quality = 85;
  info.chromaSubsampled = true;
  EXPECT_EQ(stillCaption(info)[2], "interactive quality, JPEG q85 4:2:0 (lossy)");
  EXPECT_EQ(stillFileName(info), "lensroom-rad-self-83456.png");
  // Lines too wide for a narrow frame are broken at spaces: one line at 1000 pixels, five at 64.
  DecodedImage narrow, wide;
  narrow.width = 64;
  narrow.height = wide.height = 8;
  wide.width = 1000;
  narrow.rgba.assign(64 * 8 * 4, 0);
  wide.rgba.assign(1000 * 8 * 4, 0);
  const std::vector<std::string> one = {"view birdseye  session time 0:00:01.250"};
  EXPECT_EQ(withCaption(wide, one).height, 8 + 2 * 10 + 12) << "one line at scale 2";
  EXPECT_EQ(withCaption(narrow, one).height, 8 + 5 * 10 + 6) << "five lines at scale 1";
  info.view = "../etc";
  EXPECT_EQ(stillFileName(info), "lensroom-rad-___etc-83456.png") << "no path from a name";
}

TEST(Stills, SavedViewKeepsTheFramesPixelsAboveItsCaption) {
  const Image frame = noise(64, 48, 3);
  StillInfo info{.userId = "sur", .userName = "Surgeon", .role = "surgeon", .view = "birdseye"};
  info.header.sessionTimeUs = 1'250'000;
  info.header.flags = protocol::kFrameFullQuality;
  info.header.codec = protocol::Codec::Png;
  info.header.width = 64;
  info.header.height = 48;
  const std::filesystem::path root =
      std::filesystem::temp_directory_path() / ("lensroom-stills-" + std::to_string(::getpid()));
  std::filesystem::remove_all(root);
  const std::filesystem::path dir = root / "new";  // made by saveStill
  std::filesystem::path path;
  std::string why;
  ASSERT_TRUE(saveStill(dir, decoded(frame), info, &path, &why)) << why;
  EXPECT_EQ(path, dir / "lensroom-sur-birdseye-1250.png");
  const std::string bytes = test::readFile(path);
  const Image back =
      server::decodePng(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  ASSERT_EQ(back.width, 64);
  ASSERT_GT(back.height, 48 + 3 * 10) << "three caption lines below the frame";
  EXPECT_TRUE(std::equal(frame.rgba.begin(), frame.rgba.end(), back.rgba.begin()))
      << "the frame's pixels are kept exactly";
  // The strip is dark with light text in it.
  int light = 0, dark = 0;
  for (std::size_t i = frame.rgba.size(); i < back.rgba.size(); i += 4) {
    (back.rgba[i] > 200 ? light : dark) += back.rgba[i] < 40 || back.rgba[i] > 200;
  }
  EXPECT_GT(light, 100);
  EXPECT_GT(dark, light);
  const auto text = itxtOf(bytes);
  EXPECT_EQ(text.at("Title"), "Lensroom view birdseye");
  EXPECT_EQ(text.at("Author"), "Surgeon");
  EXPECT_EQ(text.at("Description"),
            "Lensroom still saved by Surgeon [sur] (surgeon)\n"
            "view birdseye  session time 0:00:01.250  frame 0  64x48\n"
            "full quality, PNG lossless");
  // A directory that cannot be made: a clear error, nothing written.
  EXPECT_FALSE(saveStill(path / "sub", decoded(frame), info, nullptr, &why));
  EXPECT_NE(why.find(path.string()), std::string::npos) << why;
  EXPECT_FALSE(saveStill(dir, DecodedImage{}, info, nullptr, &why));
  EXPECT_EQ(why, "no image to write");
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace lensroom::client
