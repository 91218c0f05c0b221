#pragma once
// Everything temporal reads one session clock in int64 microseconds, so that a replay with the
// same inputs and times gives the same frames. No wall clock is read here.
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "renderer/core/math.h"

namespace lensroom {

using TimeUs = std::int64_t;
constexpr TimeUs kMicrosPerSecond = 1'000'000;
inline TimeUs secondsToUs(double s) {
  return static_cast<TimeUs>(s * 1e6 + (s >= 0 ? 0.5 : -0.5));
}

// The session clock: only ever advanced explicitly (by the server from its monotonic clock, by a
// journal replay, or by a test). Monotonic: set() backwards is refused (returns false).
class SessionClock {
 public:
  TimeUs now() const { return now_; }
  bool set(TimeUs t);
  void advance(TimeUs dt) { now_ += dt; }

 private:
  TimeUs now_ = 0;
};

// Slice history: FIFO of (time, depth fraction) over `spanUs`. record() appends the user's new
// depth (at the newest entry's time if `now` is earlier: times never decrease); expire(now) drops
// entries older than now - spanUs but always keeps the newest, so when scrolling stops the
// sub-volume shrinks to the current slice by itself.
struct SliceEntry {
  TimeUs t = 0;
  double depth = 0.5;
  bool operator==(const SliceEntry&) const = default;
};
struct SliceHistory {
  TimeUs spanUs = 2 * kMicrosPerSecond;
  std::deque<SliceEntry> entries;  // oldest first, times non-decreasing

  void record(TimeUs now, double depth);
  void expire(TimeUs now);
  // At time `now` (entries older than now - span ignored, newest always kept): the newest depth
  // (the current slice) and the sub-volume planes [min(oldest, newest), max(oldest, newest)].
  std::optional<double> current(TimeUs now) const;
  std::optional<std::pair<double, double>> subvolume(TimeUs now) const;
  bool operator==(const SliceHistory&) const = default;
};

// Lens history: FIFO of (time, pose) over `spanUs`, sampled at `rateHz` (a pose is recorded when
// at least 1/rate has passed since the last entry). Paused: nothing is recorded and nothing
// expires (the trace is frozen). Disabled: no trace at all (entries are cleared).
struct PoseEntry {
  TimeUs t = 0;
  Pose pose;
  bool operator==(const PoseEntry&) const = default;
};
struct LensHistory {
  TimeUs spanUs = 3 * kMicrosPerSecond;
  double rateHz = 10.0;
  bool paused = false;
  bool enabled = true;
  TimeUs pausedAt = 0;  // the clock reading when pause began (trace frozen at it)
  // At most this many entries (0: no cap): a span longer than maxEntries / rateHz is sampled
  // every spanUs / maxEntries instead, and the oldest entry goes when the cap is reached.
  std::size_t maxEntries = 0;
  std::deque<PoseEntry> entries;  // oldest first

  // Returns true if the pose was recorded.
  bool record(TimeUs now, const Pose& pose);
  void expire(TimeUs now);
  void setPaused(bool p, TimeUs now);
  void setEnabled(bool e);
  // Poses that make up the trace at `now`: entries with t >= now - span (or, paused, relative to
  // pausedAt), oldest first. Empty when disabled.
  std::vector<Pose> tracePoses(TimeUs now) const;
  std::size_t traceCount(TimeUs now) const;  // tracePoses(now).size(), without the copy
  bool operator==(const LensHistory&) const = default;
};

}  // namespace lensroom
