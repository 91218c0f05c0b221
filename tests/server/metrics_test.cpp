// The metrics registry and its Prometheus text exposition (server/metrics.h).
#include <gtest/gtest.h>

#include "server/metrics.h"

namespace lensroom::test {
namespace {

using server::Metrics;

TEST(Metrics, CountersGaugesAndHistogramsInTheTextFormat) {
  Metrics m;
  m.declare("lensroom_frames_sent_total", Metrics::Type::Counter, "Frames handed to sockets.");
  m.declare("lensroom_users_connected", Metrics::Type::Gauge, "Connected users by role.");
  m.declare("lensroom_render_seconds", Metrics::Type::Histogram, "Render time.", {0.01, 0.1, 1});
  m.declare("lensroom_refusals_total", Metrics::Type::Counter, "Refused messages by code.");
  m.add("lensroom_frames_sent_total", {{"view", "1"}});
  m.add("lensroom_frames_sent_total", {{"view", "1"}}, 2);
  m.add("lensroom_frames_sent_total", {{"view", "0"}});
  m.set("lensroom_users_connected", {{"role", "surgeon"}}, 2);
  for (double v : {0.005, 0.01, 0.05, 0.5, 7.0}) m.observe("lensroom_render_seconds", v);
  EXPECT_EQ(m.value("lensroom_frames_sent_total", {{"view", "1"}}), 3);
  const std::string t = m.text();
  EXPECT_NE(t.find("# HELP lensroom_frames_sent_total Frames handed to sockets.\n"
                   "# TYPE lensroom_frames_sent_total counter\n"
                   "lensroom_frames_sent_total{view=\"0\"} 1\n"
                   "lensroom_frames_sent_total{view=\"1\"} 3\n"),
            std::string::npos)
      << t;
  EXPECT_NE(t.find("lensroom_users_connected{role=\"surgeon\"} 2\n"), std::string::npos);
  // Buckets are cumulative, a bound includes its own value, +Inf counts everything.
  EXPECT_NE(t.find("# TYPE lensroom_render_seconds histogram\n"
                   "lensroom_render_seconds_bucket{le=\"0.01\"} 2\n"
                   "lensroom_render_seconds_bucket{le=\"0.1\"} 3\n"
                   "lensroom_render_seconds_bucket{le=\"1\"} 4\n"
                   "lensroom_render_seconds_bucket{le=\"+Inf\"} 5\n"
                   "lensroom_render_seconds_sum 7.565\n"
                   "lensroom_render_seconds_count 5\n"),
            std::string::npos)
      << t;
  // A family with no series yet has its HELP and TYPE only (no label-less ghost series).
  EXPECT_NE(t.find("# TYPE lensroom_refusals_total counter\n# HELP lensroom_render_seconds"),
            std::string::npos);
  // Families in name order.
  EXPECT_LT(t.find("lensroom_frames_sent_total"), t.find("lensroom_refusals_total"));
  EXPECT_LT(t.find("lensroom_render_seconds"), t.find("lensroom_users_connected"));
}

TEST(Metrics, LabelValuesAreEscapedAndUndeclaredNamesAreRefused) {
  Metrics m;
  m.declare("x_total", Metrics::Type::Counter, "x");
  m.add("x_total", {{"why", "a \"b\"\\c\nd"}});
  EXPECT_NE(m.text().find("x_total{why=\"a \\\"b\\\"\\\\c\\nd\"} 1\n"), std::string::npos)
      << m.text();
  EXPECT_THROW(m.add("y_total"), std::logic_error);
  EXPECT_THROW(m.observe("x_total", 1.0), std::logic_error);
  EXPECT_THROW(m.set("x_total", 1.0), std::logic_error);
}

TEST(Metrics, ResidentMemoryIsReadFromProc) {
  EXPECT_GT(server::residentMemoryBytes(), 1u << 20);
}

}  // namespace
}  // namespace lensroom::test
