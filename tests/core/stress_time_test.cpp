// Stress suite, time (docs/stress.md): a session clock after 30 days, histories with thousands of
// entries, a span of zero, equal timestamps and a clock that jumps backwards, each against exact
// integer arithmetic or the history's own invariants.
#include <gtest/gtest.h>

#include <cmath>

#include "renderer/core/scene_file.h"
#include "testkit/scenes.h"
#include "testkit/stress_cases.h"
#include "tests/support/test_support.h"

using namespace lensroom;
using namespace lensroom::test;

namespace {

constexpr TimeUs kThirtyDaysUs = 30LL * 86400 * kMicrosPerSecond;

}  // namespace

TEST(StressTime, SessionClockAfterThirtyDays) {
  EXPECT_EQ(secondsToUs(30.0 * 86400.0), kThirtyDaysUs);
  // At 2.6e6 s a double still resolves 1 us (ulp 4.7e-10 s), so one microsecond survives.
  EXPECT_EQ(secondsToUs(30.0 * 86400.0 + 1e-6), kThirtyDaysUs + 1);
  SessionClock c;
  ASSERT_TRUE(c.set(kThirtyDaysUs));
  c.advance(1);
  EXPECT_EQ(c.now(), kThirtyDaysUs + 1);
  EXPECT_FALSE(c.set(kThirtyDaysUs));  // backwards is refused
  EXPECT_EQ(c.now(), kThirtyDaysUs + 1);
}

// The frame of a 4D dataset at t = 30 days +- 5000 us, for rates whose frame boundaries fall on
// whole microseconds and rates whose do not, against exact integer arithmetic (frame rate p / q Hz:
// frame = floor((t - start) p / (q 1e6))).
TEST(StressTime, FourDFrameIndexAfterThirtyDaysIsExact) {
  Dataset d;
  d.id = "4d";
  for (int i = 0; i < 7; ++i) {
    d.frames.push_back(
        std::make_shared<const Volume>(makeVolume(2, [](int, int, int) { return 0.0; })));
  }
  d.startUs = 12345;
  struct Rate {
    std::int64_t p, q;
  };
  for (Rate r : {Rate{10000, 1}, Rate{30, 1}, Rate{24, 1}, Rate{1, 2}, Rate{30000, 1001}}) {
    d.frameRateHz = static_cast<double>(r.p) / static_cast<double>(r.q);
    for (bool loop : {true, false}) {
      d.loop = loop;
      for (TimeUs t = kThirtyDaysUs - 5000; t <= kThirtyDaysUs + 5000; ++t) {
        // (t - start) p < 2.6e12 * 3e4 = 7.8e16: exact in int64.
        const std::int64_t k = (t - d.startUs) * r.p / (r.q * 1000000);
        const int want =
            loop ? static_cast<int>(k % 7) : static_cast<int>(std::min<std::int64_t>(k, 6));
        ASSERT_EQ(d.frameIndexAt(t), want) << "rate " << r.p << "/" << r.q << " t " << t;
      }
    }
  }
}

// Thousands of entries: a 60 Hz tracker for 10 minutes into a 10 Hz, 3 s lens history, and 1000 Hz
// for 10 s into a 60 s one (10^4 entries kept); a slice history fed 10^4 scroll events.
TEST(StressTime, HistoriesWithThousandsOfEntriesKeepTheirInvariants) {
  LensHistory h;
  Pose p;
  TimeUs now = kThirtyDaysUs;
  for (int i = 0; i < 36000; ++i) {
    now = kThirtyDaysUs + static_cast<TimeUs>(std::llround(i * 1e6 / 60.0));
    p.position.x = i * 0.01;
    h.record(now, p);
  }
  // Recorded every >= 100000 us within the last 3 s: at most 31 entries, at least 29.
  EXPECT_LE(h.entries.size(), 31u);
  EXPECT_GE(h.entries.size(), 29u);
  for (std::size_t i = 0; i < h.entries.size(); ++i) {
    EXPECT_GE(h.entries[i].t, now - h.spanUs);
    if (i > 0) {
      EXPECT_GE(h.entries[i].t - h.entries[i - 1].t, 100000);
    }
  }
  LensHistory big;
  big.spanUs = 60 * kMicrosPerSecond;
  big.rateHz = 1000.0;
  for (int i = 0; i < 10000; ++i) big.record(kThirtyDaysUs + i * 1000LL, p);
  EXPECT_EQ(big.entries.size(), 10000u);
  EXPECT_EQ(big.tracePoses(kThirtyDaysUs + 9999000).size(), 10000u);

  SliceHistory s;
  double lo = 1.0, hi = 0.0;
  for (int i = 0; i < 10000; ++i) {
    // A deterministic zig-zag of depths; 1 ms apart, so the last 2 s hold the last 2001 entries.
    const double depth = 0.5 + 0.4 * std::sin(i * 0.01);
    s.record(kThirtyDaysUs + i * 1000LL, depth);
    if (i >= 10000 - 2001) lo = std::min(lo, depth), hi = std::max(hi, depth);
  }
  EXPECT_EQ(s.entries.size(), 2001u);
  const auto sub = s.subvolume(kThirtyDaysUs + 9999000);
  ASSERT_TRUE(sub);
  // The sub-volume spans the oldest and newest depth in the span (not the extremes in between).
  const double oldest = s.entries.front().depth, newest = s.entries.back().depth;
  EXPECT_EQ(sub->first, std::min(oldest, newest));
  EXPECT_EQ(sub->second, std::max(oldest, newest));
  EXPECT_GE(sub->first, lo);
  EXPECT_LE(sub->second, hi);
}

TEST(StressTime, SpanZeroAndEqualTimestamps) {
  SliceHistory s;
  s.spanUs = 0;
  s.record(5000000, 0.3);
  s.record(5000000, 0.6);  // equal timestamps: both kept, newest last
  ASSERT_EQ(s.entries.size(), 2u);
  EXPECT_EQ(*s.current(5000000), 0.6);
  EXPECT_EQ(*s.subvolume(5000000), std::make_pair(0.3, 0.6));
  // One microsecond later the span holds nothing but the newest: the sub-volume is the slice.
  EXPECT_EQ(*s.subvolume(5000001), std::make_pair(0.6, 0.6));

  LensHistory h;
  h.spanUs = 0;
  Pose a, b;
  b.position.x = 1.0;
  EXPECT_TRUE(h.record(5000000, a));
  EXPECT_FALSE(h.record(5000000, b));  // same instant: within 1/rate of the last, not recorded
  EXPECT_EQ(h.tracePoses(5000000).size(), 1u);
  EXPECT_TRUE(h.tracePoses(5000001).empty());
}

// A tracker's device clock that jumps backwards must not reorder a history: the session passes its
// own monotonic clock, but the histories keep their order whatever time they are given.
TEST(StressTime, ClockJumpingBackwardsKeepsHistoriesOrdered) {
  LensHistory h;
  Pose p;
  EXPECT_TRUE(h.record(10 * kMicrosPerSecond, p));
  EXPECT_FALSE(h.record(9 * kMicrosPerSecond, p));  // earlier than the newest entry: not recorded
  EXPECT_TRUE(h.record(10 * kMicrosPerSecond + 100000, p));
  for (std::size_t i = 1; i < h.entries.size(); ++i) EXPECT_GE(h.entries[i].t, h.entries[i - 1].t);

  SliceHistory s;
  s.record(10 * kMicrosPerSecond, 0.2);
  s.record(9 * kMicrosPerSecond, 0.7);  // a jump back of 1 s
  ASSERT_EQ(s.entries.size(), 2u);
  EXPECT_GE(s.entries[1].t, s.entries[0].t) << "times must not decrease";
  EXPECT_EQ(*s.current(10 * kMicrosPerSecond), 0.7);  // the newest depth is still the slice
}

// tests/stress/trace-thousands.json extended to 2000 lens-history entries, written as a scene file
// (the generated case), read back, and rendered: the trace union of 2000 boxes seen along y is the
// rectangle they sweep, pixel for pixel off its edges.
TEST(StressTime, TraceOfTwoThousandPosesRendersTheExactUnion) {
  Scene s = stress::loadCase("trace-thousands", artifactDir("stress-volumes"));
  User& u = s.users[0];
  u.lensHistory.entries.clear();
  for (int i = 0; i < 2000; ++i) {
    Pose p = u.lens.solid.pose;
    p.position = {-4.0 + 8.0 * i / 1999.0, 0.0, 2.0 * std::sin(i * 0.003)};
    u.lensHistory.entries.push_back({static_cast<TimeUs>(i) * 100000, p});
  }
  s.nowUs = 1999 * 100000LL;
  u.lens.solid.pose.position = {6.0, 0.0, -6.0};  // the current lens clear of the trace
  const auto file = artifactDir("stress-trace-thousands") / "trace-2000.json";
  saveSceneFile(file, s);
  Scene r = loadSceneFile(file, stress::stressLoader(artifactDir("stress-volumes")));
  ASSERT_EQ(r.users[0].lensHistory.entries.size(), 2000u);
  EXPECT_EQ(r.users[0].lensHistory, u.lensHistory);
  User& ru = r.users[0];
  ru.camera = orthoCamera(20.0);
  for (Region reg : {Region::Context, Region::Focus, Region::Sculpt})
    ru.regions[reg].mode = Mode::Hidden;
  r.transferFunctions["tr"] = constantTf(glm::dvec3(1.0), 1.0);
  const int n = 40;
  ru.viewport = {n, n};
  RenderSettings rs = exactSettings(0.5);
  rs.traceBlending = false;
  const RenderResult img = ReferenceRenderer().render(makeSnapshot(r, "main"), rs);
  int lit = 0;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const Ray ray = pixelRay(ru.camera, n, n, x, y);
      // Boxes of 3 mm centred on (cx, 0, cz) with cx in [-4, 4], cz = 2 sin(0.003 i): covered iff
      // some centre is within 1.5 mm in x and z. Edge pixels (within 0.05 mm) are left out.
      double best = kInf;
      for (int i = 0; i < 2000; ++i) {
        const double cx = -4.0 + 8.0 * i / 1999.0, cz = 2.0 * std::sin(i * 0.003);
        best = std::min(best, std::max(std::fabs(ray.origin.x - cx), std::fabs(ray.origin.z - cz)));
      }
      if (std::fabs(best - 1.5) < 0.05) continue;
      const bool in = best < 1.5;
      lit += in ? 1 : 0;
      EXPECT_EQ(img.image.pixel(x, y)[0] > 0, in) << x << "," << y;
    }
  }
  EXPECT_GT(lit, 200);  // the swept area is ~11 x 7 mm = ~300 pixels of 0.5 mm
}
