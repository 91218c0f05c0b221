// HUD geometry: the depth pie of Figure 3-6, text and the room layout, without a window.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "client/app.h"
#include "client/hud.h"
#include "tests/support/test_support.h"

namespace lensroom::client {
namespace {

TEST(ClientHud, PieArcsPlaceTheSubvolumeInsideTheLens) {
  // The dissertation's example: the lens spans 30 % of the context depth.
  const PieArcs a = pieArcs(0.2f, 0.5f, 0.25f, 0.75f);
  EXPECT_FLOAT_EQ(a.lensFrom, 0.2f);
  EXPECT_FLOAT_EQ(a.lensTo, 0.5f);
  // Float rounding of 0.2 + 0.3 * 0.25.
  EXPECT_NEAR(a.subFrom, 0.275f, 1e-6);
  EXPECT_NEAR(a.subTo, 0.425f, 1e-6);
}

TEST(ClientHud, PieArcsClampALensStickingOutAndBadNumbers) {
  const PieArcs a = pieArcs(-0.5f, 0.5f, 0.0f, 0.4f);
  EXPECT_FLOAT_EQ(a.lensFrom, 0.0f);
  EXPECT_FLOAT_EQ(a.lensTo, 0.5f);
  // The slab covers lens depth 0..0.4 = context -0.5..-0.1: outside the context, an empty arc.
  EXPECT_FLOAT_EQ(a.subFrom, 0.0f);
  EXPECT_FLOAT_EQ(a.subTo, 0.0f);
  const PieArcs n = pieArcs(NAN, INFINITY, NAN, 1.0f);
  EXPECT_TRUE(std::isfinite(n.lensFrom) && std::isfinite(n.lensTo) && std::isfinite(n.subFrom) &&
              std::isfinite(n.subTo));
  EXPECT_LE(n.subTo, n.lensTo);
}

// Area of triangles (shoelace), so the sector's area can be held against r^2 * angle / 2.
double area(const std::vector<HudVertex>& v) {
  double a = 0;
  for (std::size_t i = 0; i + 2 < v.size(); i += 3) {
    a += std::abs((v[i + 1].x - v[i].x) * (v[i + 2].y - v[i].y) -
                  (v[i + 2].x - v[i].x) * (v[i + 1].y - v[i].y)) /
         2;
  }
  return a;
}

TEST(ClientHud, SectorStartsAtTwelveOClockAndRunsClockwise) {
  std::vector<HudVertex> v;
  appendSector(v, 100, 100, 50, 0.0f, 0.25f, kPieLens);
  ASSERT_EQ(v.size() % 3, 0u);
  ASSERT_FALSE(v.empty());
  // First outer vertex straight up (y down on screen), last one at 3 o'clock.
  EXPECT_NEAR(v[1].x, 100, 1e-4);
  EXPECT_NEAR(v[1].y, 50, 1e-4);
  EXPECT_NEAR(v.back().x, 150, 1e-4);
  EXPECT_NEAR(v.back().y, 100, 1e-3);
  // 16 chords of a quarter circle: within 0.7 % of the true area (1 - sin(x)/x at x = pi/32).
  const double want = 3.14159265358979 * 50 * 50 / 4;
  EXPECT_NEAR(area(v), want, want * 0.007);
  std::vector<HudVertex> none;
  appendSector(none, 0, 0, 10, 0.5f, 0.5f, kPieLens);
  EXPECT_TRUE(none.empty());
}

TEST(ClientHud, HudDrawsThePieOnlyWithValidDepthAndShowsErrors) {
  HudInfo info;
  info.name = "Dr. Rad";
  info.role = "radiologist";
  info.connection = "connected";
  const auto without = buildHud(info, 640, 480);
  info.depthValid = true;
  info.lensStart = 0.2f;
  info.lensEnd = 0.5f;
  info.subvolumeStart = 0;
  info.subvolumeEnd = 1;
  const auto with = buildHud(info, 640, 480);
  EXPECT_GT(with.size(), without.size());
  // Green vertices lie inside the pie's circle.
  const PiePlacement p = piePlacement(640, 480);
  int green = 0;
  for (const auto& v : with) {
    if (v.r == kPieSubvolume.r && v.g == kPieSubvolume.g && v.b == kPieSubvolume.b) {
      ++green;
      EXPECT_LE(std::hypot(v.x - p.cx, v.y - p.cy), p.radius + 1e-3);
    }
  }
  EXPECT_GT(green, 0);
  EXPECT_LE(p.cx + p.radius, 640.0f);
  EXPECT_LE(p.cy + p.radius, 480.0f);
  info.error = "denied: surgeon.move_lens.radiologist";
  EXPECT_GT(buildHud(info, 640, 480).size(), with.size());
}

TEST(ClientHud, TextHasWidthAndScales) {
  std::vector<HudVertex> v;
  const float w = appendText(v, 0, 0, "abc", {1, 1, 1, 1}, 1.0f);
  EXPECT_GT(w, 0.0f);
  EXPECT_EQ(v.size() % 6, 0u);
  EXPECT_FLOAT_EQ(textWidth("abc", 2.0f), 2 * w);
  for (const auto& x : v) EXPECT_LE(x.x, w + 1e-3);
  EXPECT_FALSE(buildKeyMap({"a", "b"}, 800, 600).empty());
}

TEST(ClientHud, RoomLayoutGivesEveryUserATileBesideTheBirdseyeView) {
  for (std::size_t n : {0u, 1u, 3u, 5u, 12u}) {
    const RoomLayout l = roomLayout(n, 1920, 1080);
    ASSERT_EQ(l.tiles.size(), n);
    EXPECT_GE(l.birdseye.w, 1920.0f * 2 / 3 - 1);
    for (std::size_t i = 0; i < n; ++i) {
      const Rect& t = l.tiles[i];
      EXPECT_GE(t.x, l.birdseye.x + l.birdseye.w) << "tiles do not cover the bird's-eye view";
      EXPECT_LE(t.x + t.w, 1920.0f);
      EXPECT_LE(t.y + t.h + l.labelHeight, 1080.0f + 1e-3);
      for (std::size_t k = 0; k < i; ++k) {
        const Rect& o = l.tiles[k];
        const bool apart =
            t.x >= o.x + o.w || o.x >= t.x + t.w || t.y >= o.y + o.h || o.y >= t.y + t.h;
        EXPECT_TRUE(apart) << "tiles " << i << " and " << k << " overlap";
      }
    }
  }
}

TEST(ClientArgs, TheTokenComesFromAFileOrTheEnvironmentRatherThanTheCommandLine) {
  const std::string path = ::testing::TempDir() + "/lensroom-token-test";
  {
    std::ofstream f(path);
    f << "token-from-a-file-0001\n";
  }
  ::unsetenv("LENSROOM_TOKEN");
  auto p = parseClientArgs({"ws://h", "--token-file", path});
  ASSERT_TRUE(p.options) << p.error;
  EXPECT_EQ(p.options->token, "token-from-a-file-0001");  // the first line, without its newline
  EXPECT_FALSE(parseClientArgs({"ws://h", "--token-file", path + ".missing"}).options);
  ::setenv("LENSROOM_TOKEN", "token-from-the-env-01", 1);
  p = parseClientArgs({"ws://h"});
  ASSERT_TRUE(p.options) << p.error;
  EXPECT_EQ(p.options->token, "token-from-the-env-01");
  // An explicit token wins over the environment.
  EXPECT_EQ(parseClientArgs({"ws://h", "--token", "T"}).options->token, "T");
  ::unsetenv("LENSROOM_TOKEN");
  std::remove(path.c_str());
}

TEST(ClientArgs, ParsesTheCommandLineAndRefusesMistakes) {
  auto p = parseClientArgs(
      {"ws://127.0.0.1:9000", "--token", "T", "--view", "birdseye", "--room", "--size", "320x200"});
  ASSERT_TRUE(p.options) << p.error;
  EXPECT_EQ(p.options->view, "birdseye");
  EXPECT_TRUE(p.options->room);
  EXPECT_EQ(p.options->width, 320);
  EXPECT_FALSE(p.options->windowed) << "room mode is fullscreen unless --windowed";
  EXPECT_TRUE(
      parseClientArgs({"ws://h", "--token", "T", "--room", "--windowed"}).options->windowed);
  EXPECT_TRUE(parseClientArgs({"--help"}).help);
  EXPECT_FALSE(parseClientArgs({"ws://h"}).options) << "no token";
  EXPECT_FALSE(parseClientArgs({"http://h", "--token", "T"}).options);
  EXPECT_FALSE(parseClientArgs({"ws://h:99999", "--token", "T"}).options);
  EXPECT_FALSE(parseClientArgs({"ws://h", "--token", "T", "--size", "0x5"}).options);
  EXPECT_FALSE(parseClientArgs({"ws://h", "--token", "T", "--bogus"}).options);
  const auto u = parseServerUrl("wss://example.org/lensroom");
  ASSERT_TRUE(u);
  EXPECT_TRUE(u->tls);
  EXPECT_EQ(u->port, 443);
  EXPECT_EQ(u->path, "/lensroom");
  // Every option the parser knows is in --help.
  const std::string help = clientUsage();
  for (const char* o : {"--token", "--token-file", "LENSROOM_TOKEN", "--name", "--view", "--room",
                        "--windowed", "--fullscreen", "--size", "--no-hud", "--tracker",
                        "--calibration", "--tracker-timeout", "--tracker-device", "--help"}) {
    EXPECT_NE(help.find(o), std::string::npos) << o;
  }
}

}  // namespace
}  // namespace lensroom::client

namespace lensroom::client {
namespace {

TEST(ClientDocs, ReadmeKeyMapIsTheClientsKeyMap) {
  std::ifstream f(test::sourceDir() / "README.md");
  ASSERT_TRUE(f) << "README.md";
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string readme = ss.str();
  const auto at = readme.find("Keys (also `F1` in the window):");
  ASSERT_NE(at, std::string::npos) << "README has no Client key map";
  std::string block = readme.substr(at);
  block = block.substr(block.find("```\n") + 4);
  block = block.substr(0, block.find("```"));
  std::string want;
  for (const auto& l : keyMapLines()) want += l + "\n";
  EXPECT_EQ(block, want) << "README's key map differs from keyMapLines() in client/input.cpp";
}

}  // namespace
}  // namespace lensroom::client
