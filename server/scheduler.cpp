#include "server/scheduler.h"

#include <algorithm>
#include <limits>

namespace lensroom::server {

void Scheduler::markDirty(ViewId view, TimeUs t, bool continuous, bool first) {
  ViewState& v = views_[view];
  if (!v.dirty) v.dirtySinceUs = t;
  v.dirty = true;
  v.notBeforeUs = 0;  // input renders as soon as possible; only animation is paced
  if (continuous) v.lastContinuousUs = t;
  if (first && !continuous) v.discrete = true;
}

std::optional<RenderJob> Scheduler::next(TimeUs now, const std::function<bool(ViewId)>& subscribed,
                                         TimeUs* wakeAtUs) {
  *wakeAtUs = std::numeric_limits<TimeUs>::max();
  ViewId best = 0;
  TimeUs bestSince = std::numeric_limits<TimeUs>::max();
  bool bestDiscrete = false;
  bool found = false;
  for (auto& [id, v] : views_) {
    if (v.rendering || !subscribed(id)) continue;
    const bool moving =
        v.lastContinuousUs != INT64_MIN && now - v.lastContinuousUs < config_.refineDelayUs;
    TimeUs due = std::numeric_limits<TimeUs>::max();
    TimeUs since = 0;
    if (v.dirty) {
      due = std::max(v.notBeforeUs, v.dirtySinceUs);
      since = v.dirtySinceUs;
    } else if (v.needsRefine) {
      due = v.lastContinuousUs + config_.refineDelayUs;
      // After a quick frame of a discrete change the view did not move: the refinement is due at
      // once, and waits its turn behind requests older than that frame.
      since = std::max(due, v.refineSinceUs);
    } else {
      continue;
    }
    if (v.needsRefine && !v.dirty && moving) {
      *wakeAtUs = std::min(*wakeAtUs, due);
      continue;
    }
    if (due > now) {
      *wakeAtUs = std::min(*wakeAtUs, due);
      continue;
    }
    const bool discrete = v.dirty && v.discrete &&
                          (v.lastPriorityUs == INT64_MIN ||
                           now - v.lastPriorityUs >= config_.discretePriorityIntervalUs);
    if (!found || (discrete && !bestDiscrete) || (discrete == bestDiscrete && since < bestSince)) {
      bestSince = since;
      bestDiscrete = discrete;
      best = id;
      found = true;
    }
  }
  if (!found) return std::nullopt;
  ViewState& v = views_[best];
  const bool moving =
      v.lastContinuousUs != INT64_MIN && now - v.lastContinuousUs < config_.refineDelayUs;
  // A view that goes first for a discrete change while other views move shows the change at
  // interactive quality first, then refines: its user sees the change after one quick frame,
  // and the views that move wait for that frame, not for a full-quality one.
  bool othersMoving = false;
  for (const auto& [id, o] : views_) {
    othersMoving |= id != best && o.lastContinuousUs != INT64_MIN &&
                    now - o.lastContinuousUs < config_.refineDelayUs;
  }
  RenderJob job;
  job.view = best;
  job.fullQuality = !moving && !(bestDiscrete && othersMoving);
  job.timeUs = now;
  job.frameNumber = ++v.frames;
  if (bestDiscrete) v.lastPriorityUs = now;
  v.dirty = false;
  v.discrete = false;
  v.rendering = true;
  return job;
}

void Scheduler::finished(const RenderJob& job, bool stillAnimating) {
  ViewState& v = views_[job.view];
  v.rendering = false;
  v.needsRefine = !job.fullQuality;
  v.refineSinceUs = job.timeUs;
  v.animating = stillAnimating;
  if (stillAnimating && !v.dirty) {
    v.dirty = true;
    v.dirtySinceUs = job.timeUs;
    v.notBeforeUs = job.timeUs + config_.animationIntervalUs;
  }
}

bool Scheduler::movedSince(ViewId v, TimeUs t) const {
  auto it = views_.find(v);
  return it != views_.end() && it->second.lastContinuousUs != INT64_MIN &&
         it->second.lastContinuousUs > t;
}

bool Scheduler::dirty(ViewId v) const {
  auto it = views_.find(v);
  return it != views_.end() && (it->second.dirty || it->second.needsRefine);
}

bool Scheduler::busy(ViewId v) const {
  auto it = views_.find(v);
  return it != views_.end() && it->second.rendering;
}

std::uint64_t Scheduler::framesStarted(ViewId v) const {
  auto it = views_.find(v);
  return it == views_.end() ? 0 : it->second.frames;
}

}  // namespace lensroom::server
