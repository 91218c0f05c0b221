// A replay of a live session gives the images its clients received: a real server journals a
// session on loopback, the client keeps every full-quality frame, and a replay at each frame's
// session time renders the same image.
#include <gtest/gtest.h>

#include "server/jpeg.h"
#include "server/replay.h"
#include "tests/server/journal_util.h"
#include "tests/server/ws_test_util.h"

namespace lensroom::test {
namespace {

TEST(ReplayLive, ReplayGivesTheFramesTheClientsReceived) {
  const auto dir = tempDir("jlive");
  server::ServerConfig c = journalConfig();
  c.journalDir = (dir / "journal").string();
  c.rateMessagesPerS = 1e5;
  c.rateBurst = 1e5;
  std::ostringstream log;
  auto journal = server::DurableJournal::open(c, journalScene(), ".", log);
  std::vector<Frame> full;
  {
    server::RenderServer srv(
        c, journal->takeSession(), journal->resumeTimeUs(),
        [] { return std::make_unique<ReferenceRenderer>(); }, journal->observer());
    srv.start();
    TestClient rad(srv.port());
    rad.hello("token-radiologist-0001");
    rad.send({{"type", "subscribe"}, {"views", {"self", "birdseye"}}, {"seq", 1}});
    ASSERT_TRUE(rad.waitType("ack"));
    int seq = 2;
    auto settle = [&] {
      // Waits for the full-quality frame of the own view that includes input `seq - 1`.
      const std::int64_t want = seq - 1;
      auto f = rad.waitFrame([&](const Frame& fr) {
        return fr.header.viewId == 1 && (fr.header.flags & protocol::kFrameFullQuality) != 0 &&
               fr.header.lastInputSeq >= want;
      });
      ASSERT_TRUE(f) << "no full-quality frame after seq " << want;
    };
    rad.send({{"type", "set_preset"}, {"name", "arbitrary-focus"}, {"seq", seq++}});
    settle();
    rad.send({{"type", "lens_pose"},
              {"position", {-3, 0, 0}},
              {"orientation", {1, 0, 0, 0}},
              {"seq", seq++}});
    settle();
    rad.send({{"type", "sculpt"}, {"action", "save"}, {"seq", seq++}});
    settle();
    rad.send({{"type", "lens_nudge"}, {"translate_mm", {4, 1, 0}}, {"seq", seq++}});
    settle();
    for (const auto& f : rad.frames) {
      if ((f.header.flags & protocol::kFrameFullQuality) != 0) full.push_back(f);
    }
    srv.stop();
  }
  journal.reset();
  ASSERT_GE(full.size(), 4u);

  server::ReplayOptions o;
  o.everyRecord = false;
  for (const auto& f : full) o.at.push_back(f.header.sessionTimeUs);
  const auto r = server::replayJournal(dir / "journal" / server::kJournalFileName, o);
  EXPECT_FALSE(r.tailError);
  server::JpegEncoder enc;
  int compared = 0;
  for (const auto& f : full) {
    const std::string view = f.header.viewId == 0 ? "birdseye" : "rad";
    const server::ReplayFrame* match = nullptr;
    for (const auto& rf : r.frames) {
      if (rf.viewName == view && rf.timeUs == f.header.sessionTimeUs) match = &rf;
    }
    ASSERT_NE(match, nullptr) << "no replay frame at " << f.header.sessionTimeUs;
    const Image live = server::decodeJpeg(f.jpeg.data(), f.jpeg.size());
    const ImageMetrics m = compareImages(live, match->image);
    // The live frame is the replayed image after JPEG at quality 95, 4:4:4: its loss on these
    // smooth 48x48 renderings stays above 38 dB (measured 44-50 dB), while a frame of another
    // state (a lens 1 mm away) falls below 30 dB.
    EXPECT_GT(m.rgb.psnr, 38.0) << "frame at " << f.header.sessionTimeUs << " view " << view;
    // Same pixels, same encoder, same settings: the very bytes the client received.
    EXPECT_EQ(enc.encode(match->image, c.jpegQuality, c.jpegSubsample), f.jpeg)
        << f.header.sessionTimeUs;
    ++compared;
  }
  EXPECT_GE(compared, 4);
}

}  // namespace
}  // namespace lensroom::test
