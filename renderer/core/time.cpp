#include "renderer/core/time.h"

#include <algorithm>

namespace lensroom {

bool SessionClock::set(TimeUs t) {
  if (t < now_) return false;
  now_ = t;
  return true;
}

void SliceHistory::record(TimeUs now, double depth) {
  // Times never decrease: a clock that jumped back records at the newest entry's time.
  if (!entries.empty()) now = std::max(now, entries.back().t);
  entries.push_back({now, depth});
  expire(now);
}

void SliceHistory::expire(TimeUs now) {
  while (entries.size() > 1 && entries.front().t < now - spanUs) entries.pop_front();
}

std::optional<double> SliceHistory::current(TimeUs /*now*/) const {
  if (entries.empty()) return std::nullopt;
  return entries.back().depth;
}

std::optional<std::pair<double, double>> SliceHistory::subvolume(TimeUs now) const {
  if (entries.empty()) return std::nullopt;
  // The oldest entry still inside the span (the newest is always kept).
  const SliceEntry* oldest = &entries.back();
  for (const auto& e : entries) {
    if (e.t >= now - spanUs) {
      oldest = &e;
      break;
    }
  }
  const double a = oldest->depth, b = entries.back().depth;
  return std::make_pair(std::min(a, b), std::max(a, b));
}

bool LensHistory::record(TimeUs now, const Pose& pose) {
  if (!enabled || paused) return false;
  const double rate = rateHz > 0.0 ? rateHz : 1.0;
  auto interval = static_cast<TimeUs>(1e6 / rate);
  // A long span samples more sparsely so that the whole span fits in maxEntries poses: the trace
  // keeps its length, and its cost (one solid per pose in every frame) stays bounded.
  if (maxEntries > 0) interval = std::max(interval, spanUs / static_cast<TimeUs>(maxEntries));
  if (!entries.empty() && now - entries.back().t < interval) {
    expire(now);
    return false;
  }
  entries.push_back({now, pose});
  expire(now);
  while (maxEntries > 0 && entries.size() > maxEntries) entries.pop_front();
  return true;
}

void LensHistory::expire(TimeUs now) {
  if (paused) return;
  while (!entries.empty() && entries.front().t < now - spanUs) entries.pop_front();
}

void LensHistory::setPaused(bool p, TimeUs now) {
  if (p && !paused) pausedAt = now;
  if (!p && paused) {
    // Resume: shift the frozen trace forward by the pause length, so it fades from where it was.
    const TimeUs shift = now - pausedAt;
    for (auto& e : entries) e.t += shift;
  }
  paused = p;
}

void LensHistory::setEnabled(bool e) {
  enabled = e;
  if (!e) entries.clear();
}

std::size_t LensHistory::traceCount(TimeUs now) const {
  if (!enabled) return 0;
  const TimeUs ref = paused ? pausedAt : now;
  return static_cast<std::size_t>(
      std::count_if(entries.begin(), entries.end(),
                    [&](const PoseEntry& e) { return e.t >= ref - spanUs && e.t <= ref; }));
}

std::vector<Pose> LensHistory::tracePoses(TimeUs now) const {
  std::vector<Pose> out;
  if (!enabled) return out;
  const TimeUs ref = paused ? pausedAt : now;
  for (const auto& e : entries) {
    if (e.t >= ref - spanUs && e.t <= ref) out.push_back(e.pose);
  }
  return out;
}

}  // namespace lensroom
