// The client's JPEG decoding under limits: a frame's side is at most protocol::kMaxFrameSide (the
// server's largest max_viewport_side, so whatever a server may be configured to send decodes),
// the JPEG's own size is checked against that and against the frame header before anything is
// allocated, and a progressive JPEG of more scans than libjpeg-turbo's limit is refused (each
// scan is a pass over the whole image). The JPEGs are made here: by the server's encoder, patched
// by hand, or written byte by byte.
#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <turbojpeg.h>
#include <nlohmann/json.hpp>

#include "client/app.h"
#include "client/jpeg_decoder.h"
#include "protocol/frame_header.h"
#include "server/jpeg.h"
#include "tests/client/fake_ws_server.h"

namespace lensroom::test {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

std::vector<std::uint8_t> jpegOf(int w, int h) {
  Image im(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      std::uint8_t* p = im.pixel(x, y);
      p[0] = static_cast<std::uint8_t>(x);
      p[1] = static_cast<std::uint8_t>(y);
      p[2] = 128;
      p[3] = 255;
    }
  }
  server::JpegEncoder enc;
  return enc.encode(im, 90, false);
}

// The same JPEG with its frame header (SOF0) claiming w x h.
std::vector<std::uint8_t> claimingSize(std::vector<std::uint8_t> jpeg, int w, int h) {
  for (std::size_t i = 0; i + 9 < jpeg.size(); ++i) {
    if (jpeg[i] == 0xFF && jpeg[i + 1] == 0xC0) {
      jpeg[i + 5] = static_cast<std::uint8_t>(h >> 8);
      jpeg[i + 6] = static_cast<std::uint8_t>(h);
      jpeg[i + 7] = static_cast<std::uint8_t>(w >> 8);
      jpeg[i + 8] = static_cast<std::uint8_t>(w);
      return jpeg;
    }
  }
  ADD_FAILURE() << "no SOF0 marker";
  return jpeg;
}

// A valid progressive greyscale 8x8 JPEG (one block, all coefficients zero) of 896 scans, the
// most successive approximation allows: the DC coefficient and each of the 63 AC coefficients in
// a first scan at Al = 13 and 13 refinement scans. Both Huffman tables hold one code, "0", for
// symbol 0 (DC: no difference; AC: end of band), so each scan's data is the bit 0, padded with 1s.
std::vector<std::uint8_t> progressiveJpegOfManyScans(int* scans) {
  std::vector<std::uint8_t> j = {0xFF, 0xD8};
  j.insert(j.end(), {0xFF, 0xDB, 0x00, 0x43, 0x00});  // DQT: table 0, all ones
  j.insert(j.end(), 64, 0x01);
  j.insert(j.end(), {0xFF, 0xC2, 0x00, 0x0B, 0x08, 0x00, 0x08, 0x00, 0x08, 0x01, 0x01, 0x11,
                     0x00});                    // SOF2 8x8, 1 comp
  j.insert(j.end(), {0xFF, 0xC4, 0x00, 0x26});  // DHT: DC 0 and AC 0, one code of length 1 each
  for (std::uint8_t tc : {0x00, 0x10}) {
    j.push_back(tc);
    j.push_back(1);
    j.insert(j.end(), 15, 0);
    j.push_back(0x00);
  }
  *scans = 0;
  auto scan = [&](int ss, int se, int ah, int al) {
    j.insert(j.end(),
             {0xFF, 0xDA, 0x00, 0x08, 0x01, 0x01, 0x00, static_cast<std::uint8_t>(ss),
              static_cast<std::uint8_t>(se), static_cast<std::uint8_t>(ah << 4 | al), 0x7F});
    ++*scans;
  };
  for (int k = 0; k < 64; ++k) {
    scan(k, k, 0, 13);
    for (int al = 12; al >= 0; --al) scan(k, k, al + 1, al);
  }
  j.insert(j.end(), {0xFF, 0xD9});
  return j;
}

TEST(ClientJpegLimits, SizesAreCheckedFromTheHeaderBeforeDecoding) {
  client::JpegDecoder d;
  client::DecodedImage img;
  std::string why;
  const auto small = jpegOf(32, 24);
  ASSERT_TRUE(d.decode(small.data(), small.size(), img, &why, 32, 24)) << why;

  // A header claiming 60000 x 60000 (14 GB of RGBA) is refused from the header alone.
  img = {};
  const auto huge = claimingSize(small, 60000, 60000);
  EXPECT_FALSE(d.decode(huge.data(), huge.size(), img, &why));
  EXPECT_NE(why.find("60000x60000"), std::string::npos) << why;
  EXPECT_TRUE(img.rgba.empty());

  // Within the limit but not what the frame header says: refused before decoding.
  const auto big = claimingSize(small, 16000, 16000);
  EXPECT_FALSE(d.decode(big.data(), big.size(), img, &why, 32, 24));
  EXPECT_NE(why.find("the frame header says 32x24, the JPEG is 16000x16000"), std::string::npos)
      << why;
  EXPECT_TRUE(img.rgba.empty());

  // A frame wider than the old 4096 cap, as a server with a larger max_viewport_side sends it.
  const auto wide = jpegOf(5000, 8);
  ASSERT_TRUE(d.decode(wide.data(), wide.size(), img, &why, 5000, 8)) << why;
  EXPECT_EQ(img.width, 5000);
  const int side = protocol::kMaxFrameSide + 8;
  const auto over = claimingSize(small, side, 8);
  EXPECT_FALSE(d.decode(over.data(), over.size(), img, &why));
  EXPECT_NE(why.find("1.." + std::to_string(protocol::kMaxFrameSide)), std::string::npos) << why;
}

TEST(ClientJpegLimits, AProgressiveJpegOfTooManyScansIsRefused) {
  int scans = 0;
  const auto many = progressiveJpegOfManyScans(&scans);
  ASSERT_GT(scans, 500) << "libjpeg-turbo's limit";
  // The stream itself is a valid JPEG: TurboJPEG without the limit decodes it.
  tjhandle t = tjInitDecompress();
  std::vector<std::uint8_t> px(8 * 8 * 4);
  EXPECT_EQ(tjDecompress2(t, many.data(), many.size(), px.data(), 8, 0, 8, TJPF_RGBA, 0), 0)
      << tjGetErrorStr2(t);
  tjDestroy(t);

  client::JpegDecoder d;
  client::DecodedImage img;
  std::string why;
  EXPECT_FALSE(d.decode(many.data(), many.size(), img, &why, 8, 8));
  EXPECT_NE(why.find("500 scans"), std::string::npos) << why;
}

TEST(ClientJpegLimits, TheSessionDropsAndCountsFramesBeyondTheLimits) {
  constexpr std::uint32_t kView = 1;
  auto frame = [](std::uint64_t n, const std::vector<std::uint8_t>& jpeg, int w, int h) {
    protocol::FrameHeader hd;
    hd.viewId = kView;
    hd.frameNumber = n;
    hd.width = static_cast<std::uint16_t>(w);
    hd.height = static_cast<std::uint16_t>(h);
    hd.payloadBytes = static_cast<std::uint32_t>(jpeg.size());
    std::vector<std::uint8_t> m;
    protocol::encodeFrameHeader(hd, m);
    m.insert(m.end(), jpeg.begin(), jpeg.end());
    return FakeMessage{true, m};
  };
  const json welcome = {
      {"type", "welcome"},
      {"you", {{"id", "rad"}, {"name", "R"}, {"role", "radiologist"}, {"view", kView}}},
      {"views", {{{"id", 0}, {"name", "birdseye"}}, {{"id", kView}, {"name", "rad"}}}}};
  int scans = 0;
  const auto small = jpegOf(32, 24);
  FakeServer srv({textMessage(welcome.dump()), frame(1, jpegOf(5000, 8), 5000, 8),
                  frame(2, claimingSize(small, 60000, 60000), 60000, 60000),
                  frame(3, claimingSize(small, 16000, 16000), 32, 24),
                  frame(4, progressiveJpegOfManyScans(&scans), 8, 8), frame(5, small, 32, 24)});
  ASSERT_GT(srv.port(), 0);
  client::SessionOptions o;
  o.url.host = "127.0.0.1";
  o.url.port = srv.port();
  o.token = "token-radiologist-0001";
  std::string log;
  o.log = [&](const std::string& line) { log += line + "\n"; };
  client::ClientSession s(o);
  const auto end = std::chrono::steady_clock::now() + 20s;  // never asserted as a duration
  while (std::chrono::steady_clock::now() < end && s.framesReceived() + s.decodeFailures() < 5) {
    s.poll(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(s.framesReceived(), 2u) << "the 5000x8 frame and the last one";
  EXPECT_EQ(s.decodeFailures(), 3u);
  // Why each was dropped: the frame header's size, the JPEG's against it, the scans.
  EXPECT_NE(log.find("60000x60000 pixels"), std::string::npos) << log;
  EXPECT_NE(log.find("the JPEG is 16000x16000"), std::string::npos) << log;
  EXPECT_NE(log.find("500 scans"), std::string::npos) << log;
  const client::ViewFrame* f = s.frame(kView);
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->header.frameNumber, 5u);
}

}  // namespace
}  // namespace lensroom::test
